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
#include "dataio/retarget.h"
#include "dataio/skeleton.h"
#include "lib/windows/layout.h"
#include "lib/windows/subjects.h"

namespace silk {

// ---- File selection ----
// Every *.bvh (any case) directly inside each folder (a path may also be one .bvh file), in
// the order the paths are given, each folder's files sorted by path, duplicates removed (the
// first file is the one whose skeleton is trained: files of other rigs are retargeted onto it). With a non-empty `subjects`, only files whose subject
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
//
// Files of another skeleton than the one trained (the first file's, or `onto`'s) are mapped
// (FindJointMap), resampled to its frame rate and retargeted onto it (docs/retargeting.md); their
// cache key includes the first file's bytes, or `onto`'s profile.
struct TrainingSkeleton {
  Skeleton skeleton;
  FeatureRig rig;
  double fps = 30;
  RigProfile profile;
};
// The skeleton, rig, frame rate and rig profile of one BVH file (e.g. the first of a run, for
// MPI ranks that each load a share of the files).
TrainingSkeleton TrainingSkeletonOfFile(const std::string& path);
TrainingCorpus LoadTrainingCorpus(const std::vector<std::string>& bvh_files,
                                  const std::string& cache_dir, const DataOptions& options,
                                  CorpusLoadStats* stats = nullptr,
                                  const TrainingSkeleton* onto = nullptr);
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
// Mean and population std of every feature over all the frames WindowFeaturesOf gives of all
// the windows (up to rounding: each take's velocities are computed once, not per window); a
// std under 1e-4 is stored as 1.
Normalisation ComputeNormalisation(const TrainingCorpus& corpus,
                                   const std::vector<WindowRef>& windows,
                                   const DataOptions& options);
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
// What is given inside the gap of one training window (--extra-keys/--known-root):
// `keys` = missing-frame indices 0..missing-1 (window frame kContextFrames + m) whose pose is
// an input (RowKnown::kKey), `root` = the trajectory of every other missing frame is an input
// (RowKnown::kRootOnly). Needs options.known_mask.
struct WindowControl {
  std::vector<int> keys;
  bool root = false;
};
// Frames 0 .. 10 + missing of each window; missing in kMinMissing..options.max_missing (any
// value 1..options.max_missing is accepted for validation). `controls` (one per window, or
// null: nothing given inside the gaps) say what else the input holds.
Batch MakeBatch(const TrainingCorpus& corpus, const std::vector<WindowRef>& windows, int missing,
                const Normalisation& norm, const DataOptions& options,
                const std::vector<WindowControl>* controls = nullptr);
// The controls of the `count` windows of training step `step`: with probability `extra_keys`
// 1-3 distinct keys (uniform count, uniform frames among the `missing`), with probability
// `known_root` the root path; independent draws. A function of (seed, step) only, so resumed
// runs draw the same.
std::vector<WindowControl> DrawWindowControls(uint64_t seed, int64_t step, int count, int missing,
                                              double extra_keys, double known_root);
// How a training step draws its gap length M in kMinMissing..max_missing (--gap-draw): uniform
// (the design's), or inverse: with probability proportional to 1/M, so short gaps come more
// often (docs/training.md, "Gap lengths").
enum class GapDraw { kUniform, kInverse };
GapDraw ParseGapDraw(const std::string& text);  // uniform | inverse; throws silk::Error
const char* GapDrawName(GapDraw draw);
// One gap length from the caller's generator, drawn as `draw` says.
int DrawMissingLength(std::mt19937_64& rng, int max_missing = kMaxMissing,
                      GapDraw draw = GapDraw::kUniform);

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
