#pragma once

// Running a trained SILK model on gaps: the model file is loaded once, its skeleton and feature
// layout checked against the input, and every gap window is turned into model input exactly as
// training windows are (canonicalised at the start keyframe, [pose, velocity] z-scored with the
// model's statistics, missing frames zero in normalised space, or with --fill slerp the z-scored
// SlerpMissingInputs; with --velocity full only the pose part of the output is used; with
// --pose-space local input poses carry local rotations and the output's are composed back). Windows
// of the same length go through one forward pass (in batches of at most `max_batch`).

#include <memory>
#include <string>
#include <vector>

#include "lib/model/model_file.h"
#include "lib/model/silk_model.h"
#include "lib/windows/gaps.h"
#include "lib/windows/layout.h"

namespace silk {

class Inbetweener {
 public:
  // Throws silk::Error naming the file if it is missing, damaged or not a silk model.
  explicit Inbetweener(const std::string& model_path, const std::string& device = "",
                       int max_batch = 64);
  ~Inbetweener();

  const ModelFile& model_file() const { return file_; }
  const std::string& path() const { return path_; }
  // The rig the model was trained with (pelvis and forward axis), to compute input features.
  FeatureRig rig() const { return rig_; }
  // Whether the model has the known-mask inputs (keys inside a gap, a given root path).
  bool known_mask() const { return options_.known_mask; }
  // Refuses (silk::Error naming the first difference) input of another skeleton, or poses
  // computed with another rig (pelvis, forward axis).
  void CheckInput(const Skeleton& skeleton, const FeatureRig& input_rig) const;

  // generated->at(i) = the missing rows of windows[i], world frame (the PoseFiller contract).
  void Predict(const std::vector<GapWindow>& windows, std::vector<PoseMatrix>* generated);
  PoseFiller Filler();

 private:
  std::string path_;
  ModelFile file_;
  Normalisation norm_;
  DataOptions options_;
  FeatureRig rig_;
  std::vector<int> parents_;  // of the model's skeleton, for --pose-space local
  int max_batch_;
  std::unique_ptr<cl::Runtime> rt_;
  std::unique_ptr<SilkModel> model_;
  std::unique_ptr<Arena> arena_;
};

}  // namespace silk
