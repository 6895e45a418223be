#pragma once

// The model's view of a window, shared by training (lib/train), filling (lib/fill) and the
// model file (lib/model): window geometry (the 10 context frames), the ablation switches that
// change the feature layout, the feature counts, the layout JSON recorded in a model file,
// local/root pose conversions, normalisation statistics and the --fill slerp input rows.
// ../shared/spec/silk-design.md section 1; decisions in docs/training-data.md.

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "dataio/features.h"
#include "dataio/skeleton.h"

namespace silk {

// ---- Window geometry (the design's; --max-missing may lengthen the windows) ----
inline constexpr int kContextFrames = 10;  // the last one (index 9) is the start keyframe
inline constexpr int kMinMissing = 5;
inline constexpr int kMaxMissing = 30;        // the design's longest training gap
inline constexpr int kMaxMissingLimit = 120;  // the longest --max-missing accepted
// 10 context + 30 missing + target + 1 frame for the target's velocity.
inline constexpr int kWindowLength = kContextFrames + kMaxMissing + 2;  // 42
// Frames of a window that can appear in a batch: 0 .. 10 + kMaxMissing.
inline constexpr int kWindowFeatureFrames = kWindowLength - 1;  // 41
inline constexpr int kAnchorFrame = kContextFrames - 1;         // canonicalised at index 9
// The same for a longest gap of `max_missing` frames: 10 + max_missing + 2 and one less.
constexpr int WindowLengthFor(int max_missing) { return kContextFrames + max_missing + 2; }
constexpr int WindowFeatureFramesFor(int max_missing) { return WindowLengthFor(max_missing) - 1; }

// ---- Ablation switches of `silk train` ----
enum class PoseSpace { kRoot, kLocal };            // --pose-space root|local
enum class VelocityMode { kNone, kInput, kFull };  // --velocity none|input|full
enum class MissingFill { kZeros, kSlerp };         // --fill zeros|slerp

struct DataOptions {
  PoseSpace pose_space = PoseSpace::kRoot;
  VelocityMode velocity = VelocityMode::kInput;
  MissingFill fill = MissingFill::kZeros;
  bool keyframe_position = false;  // --keypos (a model input embedding)
  int window_offset = 5;           // --window-offset (the paper's 5; the old default 20)
  // --max-missing: the longest gap drawn in training (the design's 30); windows are
  // 10 + max_missing + 2 frames. Not part of the feature layout: a model trained with any value
  // fills gaps of any length.
  int max_missing = kMaxMissing;
  // Known-mask inputs (docs/training-data.md "Known rows"): kKnownMaskColumns more
  // input columns per frame that flag which channel groups of the row are given (root
  // trajectory, the rest of the pose, the velocity), so that keys inside a gap and a given root
  // path can be fed to the model. Recorded in the feature layout as "known_mask": true (absent
  // in older files: no mask). Needs --fill zeros.
  bool known_mask = false;
};

// The known-mask columns, appended after the pose and velocity values of an input row: raw 0/1
// flags whose normalisation statistics are mean 0, std 1 / kMaskInputScale, so the model sees
// 0 or kMaskInputScale. Adam moves a weight by about lr per step whatever its input's scale, so
// the scale is the learning-rate multiplier of the zero-initialised mask weights: at a
// fine-tune's low learning rate they must grow fast enough to tell a given root path from a
// missing one (docs/training.md).
inline constexpr int kKnownMaskColumns = 3;
inline constexpr double kMaskInputScale = 10.0;
// After the mask, the given root path of a RowKnown::kRootOnly row: its 4 trajectory values
// (x, z, cos, sin) z-scored with the trajectory's statistics, in columns of their own (0 in
// every other row). Not in the trajectory columns: there a missing row's 0 would mean "the
// mean trajectory is given", and the copy a fine-tune learns for given paths leaked into
// unconditioned gaps (docs/training.md). kControlColumns = all columns the mask adds.
inline constexpr int kGivenRootColumns = 4;
inline constexpr int kControlColumns = kKnownMaskColumns + kGivenRootColumns;
inline constexpr int kMaskRoot = 0;      // trajectory (x, z, cos, sin) of the pose given
inline constexpr int kMaskPose = 1;      // the other pose values given
inline constexpr int kMaskVelocity = 2;  // the velocity values given
// What an input row holds: context and target rows everything; a key inside the gap its pose
// (its velocity is not known: the neighbouring frames are generated); a frame of a gap with a
// given root path its trajectory only; a missing frame nothing (all zero).
enum class RowKnown { kAll, kKey, kRootOnly, kNone };

// Throws silk::Error for a window offset < 1 or a max_missing outside
// kMinMissing..kMaxMissingLimit (every switch is implemented).
void CheckDataOptions(const DataOptions& options);
// Parsers for the CLI spellings; throw silk::Error listing the accepted words.
PoseSpace ParsePoseSpace(const std::string& text);
VelocityMode ParseVelocityMode(const std::string& text);
MissingFill ParseMissingFill(const std::string& text);
std::string ToString(PoseSpace value);
std::string ToString(VelocityMode value);
std::string ToString(MissingFill value);

// Model sizes for these options: d_in = 18J + 8 (9J + 4 without velocities), d_out = 9J + 4
// (18J + 8 with --velocity full: [pose, velocity], the pose first).
// InputValueCount: the pose and velocity values of an input row (what WindowFeatures and
// SlerpMissingInputs hold); InputFeatureCount = the model's d_in, those plus the known-mask
// columns when options.known_mask.
int InputValueCount(int joints, const DataOptions& options);
int InputFeatureCount(int joints, const DataOptions& options);
int OutputFeatureCount(int joints, const DataOptions& options);

// The skeleton as JSON for the model file (lib/model/model_file.h CheckCompatible reads "joints",
// each with "name" and "parent"): {"joints": [{"name", "parent", "offset", "channels",
// "end_site"}...]}.
// The same JSON as the "skeleton" of a feature stream header (dataio/feature_stream.h).
nlohmann::json SkeletonJson(const Skeleton& skeleton);
// The inverse (a model file's skeleton); throws silk::Error naming `source_name` if malformed.
Skeleton SkeletonOfJson(const nlohmann::json& skeleton, const std::string& source_name);
// The feature layout for the model file: pelvis (index and name), forward axis, pose space,
// velocity mode, fill, keypos, d_in, d_out. `silk fill` builds the same from its input to
// compare (CheckCompatible).
nlohmann::json FeatureLayoutJson(const Skeleton& skeleton, const FeatureRig& rig,
                                 const DataOptions& options);
// --pose-space local: the pose's 6J orientation block holds each joint's local-to-parent
// rotation L_j = R_parent^-1 R_j (R = root-space rotations; the root joint keeps its
// root-space one); trajectory and positions stay as they are. RootPoseOfLocalPose is the
// inverse (R_j = R_parent L_j, the 6D Gram-Schmidted first, so a model's output works).
// In place allowed (out == in). Velocities are always computed from root-space poses.
std::vector<int> JointParents(const Skeleton& skeleton);  // throws if a parent comes later
void LocalPoseOfRootPose(const double* root_pose, const std::vector<int>& parents,
                         double* local_pose);
void RootPoseOfLocalPose(const double* local_pose, const std::vector<int>& parents,
                         double* root_pose);

// ---- Normalisation ----

struct Normalisation {
  std::vector<double> input_mean, input_std, output_mean, output_std;
};
// A feature std under this is stored as 1.
inline constexpr double kMinStd = 1e-4;

// Statistics of the input values extended by the known-mask columns (mean 0, std
// 1 / kMaskInputScale) and the given-root columns (the trajectory's statistics) when
// options.known_mask and they are not there yet (input_mean has InputValueCount entries).
void ExtendNormalisationForMask(int joints, const DataOptions& options, Normalisation* norm);

// One model input row (InputFeatureCount values, normalised) from `raw` (InputValueCount
// unnormalised values; unused for RowKnown::kNone) for a row that holds `known`:
//   kAll: every value z-scored; kKey: the pose z-scored, the velocity 0; kRootOnly: all 0 but
//   the given-root columns (the 4 trajectory values z-scored); kNone: all 0 (0 = the mean in
//   normalised space, as the design's zero-filled missing frames). With options.known_mask the mask
//   columns get 1/0 for root, pose and velocity. Without it only kAll and kNone are allowed
//   (throws).
void WriteInputRow(const double* raw, RowKnown known, int joints, const Normalisation& norm,
                   const DataOptions& options, float* row);

// --fill slerp: the unnormalised input rows (missing x InputFeatureCount) of the missing frames
// between a start keyframe and a target pose (both in the same frame, e.g. canonical): poses
// InterpolatePoses (lib/windows/gaps.h), and, with velocities, the velocity of each interpolated
// pose to the next one (the last one to the target), the (t, t+1) rule of frames from the
// target on. Training (MakeBatch) and inference (Inbetweener::Predict) both use it.
// Poses are in options.pose_space; `parents` (JointParents) gives J and, for local poses, the
// way back to root space that the velocities need.
std::vector<double> SlerpMissingInputs(const double* start_pose, const double* target_pose,
                                       const std::vector<int>& parents, int missing, double fps,
                                       const DataOptions& options);
}  // namespace silk
