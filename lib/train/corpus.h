#pragma once

// The training-data pipeline (../shared/spec/silk-design.md section 1, "Inputs", "Training"):
// BVH files selected by subject -> root-space poses (cached per file) -> 42-frame windows ->
// per-window canonicalisation, velocities, z-scoring -> float32 batches for the model.
// Decisions the design leaves open are in docs/training-data.md.

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "dataio/features.h"
#include "dataio/lafan1.h"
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
};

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
int InputFeatureCount(int joints, const DataOptions& options);
int OutputFeatureCount(int joints, const DataOptions& options);

// ---- File selection ----

// Subject tokens and lists: SubjectOfFileName, ParseSubjectList, FormatSubjectList
// (dataio/lafan1.h).
// Every *.bvh (any case) directly inside each folder (a path may also be one .bvh file),
// sorted by path, duplicates removed. With a non-empty `subjects`, only files whose subject
// token is in it (files without a token are left out); with an empty one, all files. Throws
// silk::Error if a path does not exist or nothing is selected.
std::vector<std::string> SelectBvhFiles(const std::vector<std::string>& paths,
                                        const std::vector<int>& subjects);

// ---- Per-file features, cached ----

struct Take {
  std::string path;  // the BVH file
  std::string name;  // file name without ".bvh", e.g. "walk4_subject1"
  std::optional<int> subject;
  double fps = 30.0;
  FeatureRig rig;
  // frame_count x PoseSize(J), world frame, values rounded to float32 (what the cache
  // holds), so a run from the cache sees exactly the same numbers as the first run.
  PoseMatrix poses;
};

struct TrainingCorpus {
  Skeleton skeleton;        // of the first file; every other file has the same joint names/parents
  FeatureRig rig;           // the same for every file (else an error)
  std::vector<Take> takes;  // in the order of the files given
};

struct CorpusLoadStats {
  int files = 0;
  int parsed = 0;      // BVH parsed (cache miss or no cache)
  int from_cache = 0;  // loaded from the cache without parsing BVH
  double seconds = 0;
};

// Features of every file. `cache_dir` empty: no cache; else the folder (created if missing)
// holding one feature stream per file, named "<name>.<key>.silkfeat" with key = FNV-1a 64 of
// the BVH bytes, the feature options and the cache format version. A damaged cache entry is
// recomputed (with a warning on stderr). Throws silk::Error naming the file for a corrupt BVH
// and naming both files for a skeleton (joint names / parents) or rig mismatch.
TrainingCorpus LoadTrainingCorpus(const std::vector<std::string>& bvh_files,
                                  const std::string& cache_dir, const DataOptions& options,
                                  CorpusLoadStats* stats = nullptr);

// The skeleton as JSON for the model file (lib/model_file.h CheckCompatible reads "joints",
// each with "name" and "parent"): {"joints": [{"name", "parent", "offset", "channels",
// "end_site"}...]}.
// The same JSON as the "skeleton" of a feature stream header (dataio/feature_stream.h).
nlohmann::json SkeletonJson(const Skeleton& skeleton);
// The feature layout for the model file: pelvis (index and name), forward axis, pose space,
// velocity mode, fill, keypos, d_in, d_out. `silk fill` builds the same from its input to
// compare (CheckCompatible).
nlohmann::json FeatureLayoutJson(const Skeleton& skeleton, const FeatureRig& rig,
                                 const DataOptions& options);

// ---- Split and windows ----

// Validation takes held out from the training files: `names` (file names without ".bvh");
// nullopt = the default kDefaultValidationTakes present among the files, or, if none of them
// is, the last take in file order (when there are at least two). An empty list = no
// validation. Throws silk::Error for a name that is not among the files or when no training
// take would be left.
inline const std::vector<std::string> kDefaultValidationTakes = {"walk4_subject1",
                                                                 "push1_subject2"};
struct TakeSplit {
  std::vector<int> train;  // take indices
  std::vector<int> validation;
};
TakeSplit SplitTakes(const TrainingCorpus& corpus,
                     const std::optional<std::vector<std::string>>& validation_names);

struct WindowRef {
  int take = 0;
  int start = 0;  // first frame of the window in the take
  bool operator==(const WindowRef& other) const {
    return take == other.take && start == other.start;
  }
};
// Windows of `length` frames (WindowLengthFor(max_missing), by default the design's 42) every
// `offset` frames, start + length <= n.
int TrainingWindowCount(int frame_count, int offset, int length = kWindowLength);
std::vector<WindowRef> MakeWindows(const TrainingCorpus& corpus, const std::vector<int>& takes,
                                   int offset, int length = kWindowLength);

// Unnormalised features of frames 0 .. WindowFeatureFramesFor(options.max_missing)-1 of a
// window (the window is WindowLengthFor(options.max_missing) frames long), canonicalised so
// that frame kAnchorFrame is at the origin facing +X. Row-major (frames x d), double.
// Input = [pose, velocity]: frame t < kContextFrames uses the pair (t-1, t) (frame 0 the frame
// before the window when the take has one, else (0, 1)); t >= kContextFrames (a possible
// target keyframe) uses (t, t+1), from the root-space poses; with --pose-space local the pose
// part is then LocalPoseOfRootPose. Output = pose ([pose, velocity], the input row, with
// --velocity full).
struct WindowFeatures {
  int frames = 0;
  int d_in = 0;
  int d_out = 0;
  std::vector<double> inputs;
  std::vector<double> outputs;
};
WindowFeatures WindowFeaturesOf(const TrainingCorpus& corpus, const WindowRef& window,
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
// Mean and population std of every feature over all the frames WindowFeaturesOf gives of all
// the windows; a std under 1e-4 is stored as 1.
Normalisation ComputeNormalisation(const TrainingCorpus& corpus,
                                   const std::vector<WindowRef>& windows,
                                   const DataOptions& options);
inline constexpr double kMinStd = 1e-4;

// ---- Batches ----

struct Batch {
  int batch = 0;
  int frames = 0;  // T = kContextFrames + missing + 1
  int missing = 0;
  int d_in = 0;
  int d_out = 0;
  // (batch, frames, d_in) row-major, normalised; missing rows 0 (--fill zeros) or the z-scored
  // SlerpMissingInputs (--fill slerp).
  std::vector<float> inputs;
  std::vector<float> outputs;  // (batch, frames, d_out) row-major, normalised, every frame
};
// Frames 0 .. 10 + missing of each window; missing in kMinMissing..options.max_missing (any
// value 1..options.max_missing is accepted for validation).
Batch MakeBatch(const TrainingCorpus& corpus, const std::vector<WindowRef>& windows, int missing,
                const Normalisation& norm, const DataOptions& options);

// --fill slerp: the unnormalised input rows (missing x InputFeatureCount) of the missing frames
// between a start keyframe and a target pose (both in the same frame, e.g. canonical): poses
// InterpolatePoses (dataio/fill.h), and, with velocities, the velocity of each interpolated
// pose to the next one (the last one to the target), the (t, t+1) rule of frames from the
// target on. Training (MakeBatch) and inference (Inbetweener::Predict) both use it.
// Poses are in options.pose_space; `parents` (JointParents) gives J and, for local poses, the
// way back to root space that the velocities need.
std::vector<double> SlerpMissingInputs(const double* start_pose, const double* target_pose,
                                       const std::vector<int>& parents, int missing, double fps,
                                       const DataOptions& options);

// Uniform in kMinMissing..max_missing from the caller's generator.
int DrawMissingLength(std::mt19937_64& rng, int max_missing = kMaxMissing);

// Deterministic data order: epoch e visits the windows in a Fisher-Yates permutation driven
// by std::mt19937_64(seed + e); batches run on across epoch ends, so all are full. The
// position (epoch, index into the permutation) is all a resumed run needs.
class WindowSampler {
 public:
  WindowSampler(std::vector<WindowRef> windows, uint64_t seed);
  std::vector<WindowRef> Next(int batch_size);
  struct Position {
    uint64_t epoch = 0;
    uint64_t index = 0;
  };
  Position position() const { return {epoch_, index_}; }
  void Seek(const Position& position);
  size_t window_count() const { return windows_.size(); }

 private:
  void Permute();
  std::vector<WindowRef> windows_;
  uint64_t seed_;
  uint64_t epoch_ = 0;
  uint64_t index_ = 0;
  std::vector<size_t> order_;
};

}  // namespace silk
