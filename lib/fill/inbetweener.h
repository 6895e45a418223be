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

#include "dataio/fill.h"
#include "dataio/metrics.h"
#include "dataio/training_data.h"
#include "lib/model_file.h"
#include "lib/silk_model.h"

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

// A pose filler as a benchmark method (dataio/metrics.h): each window's frames become poses
// (through FK with the benchmark's constant offsets, features of `rig`), the filler fills the
// gap (all windows of a length in one call), and the prediction is scored as a user receives
// it: reconstructed to local rotations and root position through analytic IK on `ik_chains`
// of `skeleton` (the test files' skeleton), as `silk fill` writes a BVH.
Method PoseFillerBenchmarkMethod(PoseFiller filler, const FeatureRig& rig, const Skeleton& skeleton,
                                 const BenchmarkSkeleton& fk_skeleton,
                                 const std::vector<IkChain>& ik_chains, const std::string& name);

// Poses (PoseOfGlobal layout) of frames 0 .. frames-1 of a benchmark window.
PoseMatrix BenchmarkWindowPoses(const BenchmarkSkeleton& fk_skeleton, const BenchmarkWindow& window,
                                const FeatureRig& rig, int frames);

// The model as a benchmark method: PoseFillerBenchmarkMethod of its filler, after checking
// that `skeleton` suits the model.
Method ModelBenchmarkMethod(std::shared_ptr<Inbetweener> model, const Skeleton& skeleton,
                            const BenchmarkSkeleton& fk_skeleton,
                            const std::vector<IkChain>& ik_chains, const std::string& name);

}  // namespace silk
