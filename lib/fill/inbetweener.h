#pragma once

// Running a trained SILK model on gaps: the model file is loaded once, its skeleton and feature
// layout checked against the input, and every gap window is turned into model input exactly as
// training windows are (canonicalised at the start keyframe, [pose, velocity] z-scored with the
// model's statistics, missing frames zero in normalised space, or with --fill slerp the z-scored
// SlerpMissingInputs; with --velocity full only the pose part of the output is used; with
// --pose-space local input poses carry local rotations and the output's are composed back). Windows
// of the same length go through one forward pass (in batches of at most `max_batch`).

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "dataio/mirror.h"
#include "lib/fill/interpolation_blend.h"
#include "lib/model/model_file.h"
#include "lib/model/silk_model.h"
#include "lib/windows/gaps.h"
#include "lib/windows/layout.h"

namespace silk {

// The end correction of one window's model output. `truth`: the window's poses in its canonical
// frame (CanonicalWindowPoses; only the known rows are read); `output`: the model's poses for
// every row, same frame and root-pose space; `generated`: its missing rows (rows
// kContextFrames .. target_row() - 1 of `output`), corrected in place. The model's error at the
// rows whose whole pose it was given (the start keyframe, the keys, the target keyframe), truth -
// output, is blended linearly between each two consecutive such rows and added to every missing
// row between them: the generated motion then meets the given frames as the model's own error
// there fades in and out.
void CorrectToKnownRows(const GapWindow& window, const PoseMatrix& truth, const PoseMatrix& output,
                        PoseMatrix* generated);

class Inbetweener {
 public:
  // Throws silk::Error naming the file if it is missing, damaged or not a silk model.
  explicit Inbetweener(const std::string& model_path, const std::string& device = "",
                       int max_batch = 64);
  ~Inbetweener();

  const ModelFile& model_file() const { return file_; }
  const std::string& path() const { return path_; }
  // The skeleton the model was trained on, its input statistics and its data options.
  const Skeleton& skeleton() const { return skeleton_; }
  const Normalisation& normalisation() const { return norm_; }
  const DataOptions& data_options() const { return options_; }
  // The rig the model was trained with (pelvis and forward axis), to compute input features.
  FeatureRig rig() const { return rig_; }
  // Whether the model has the known-mask inputs (keys inside a gap, a given root path).
  bool known_mask() const { return options_.known_mask; }
  // Refuses (silk::Error naming the first difference) input of another skeleton, or poses
  // computed with another rig (pelvis, forward axis).
  void CheckInput(const Skeleton& skeleton, const FeatureRig& input_rig) const;

  // The end correction (on unless turned off; docs/fill.md, "End correction"): the model's
  // output is shifted to meet the frames it is given (CorrectToKnownRows).
  void set_end_correction(bool on) { end_correction_ = on; }
  bool end_correction() const { return end_correction_; }

  // The mirror average (docs/fill.md, "Mirror average"): with a pairing (MirrorMapOf the
  // input's skeleton and rig()), each gap is also filled mirrored left/right, and the two fills,
  // the second mirrored back, are averaged; nullopt: one fill (the default).
  void set_mirror_average(std::optional<MirrorMap> map) { mirror_ = std::move(map); }
  bool mirror_average() const { return mirror_.has_value(); }

  // The model file's interpolation blend (docs/fill.md, "Interpolation blend"; empty when it
  // has none), applied to every gap without keys or a given root path unless turned off.
  const InterpolationBlend& interpolation_blend() const { return blend_; }
  void set_interpolation_blend(bool on) { blend_on_ = on; }
  bool interpolation_blend_on() const { return blend_on_ && !blend_.empty(); }

  // generated->at(i) = the missing rows of windows[i], world frame (the PoseFiller contract).
  void Predict(const std::vector<GapWindow>& windows, std::vector<PoseMatrix>* generated);
  PoseFiller Filler();

 private:
  std::string path_;
  ModelFile file_;
  Skeleton skeleton_;
  Normalisation norm_;
  DataOptions options_;
  FeatureRig rig_;
  std::vector<int> parents_;  // of the model's skeleton, for --pose-space local
  int max_batch_;
  bool end_correction_ = true;
  std::optional<MirrorMap> mirror_;
  InterpolationBlend blend_;
  bool blend_on_ = true;

  // Predict before the interpolation blend.
  void PredictUnblended(const std::vector<GapWindow>& windows, std::vector<PoseMatrix>* generated);

  // One fill of every window (Predict without the mirror average).
  void PredictOnce(const std::vector<GapWindow>& windows, std::vector<PoseMatrix>* generated);
  std::unique_ptr<cl::Runtime> rt_;
  std::unique_ptr<SilkModel> model_;
  std::unique_ptr<Arena> arena_;
};

}  // namespace silk
