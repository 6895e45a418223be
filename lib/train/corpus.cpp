#include "lib/train/corpus.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <iostream>
#include <memory>
#include <set>

#include "dataio/bvh.h"
#include "dataio/joint_map.h"
#include "dataio/retarget.h"
#include "dataio/feature_stream.h"
#include "dataio/rotation.h"
#include "lib/model/model_file.h"  // Fnv1a64
#include "lib/util/atomic_file.h"
#include "lib/util/error.h"
#include "lib/util/text.h"
#include "lib/windows/gaps.h"

namespace silk {

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// Bump when the cached content or its meaning changes: old entries are then ignored.
constexpr const char* kCacheVersion = "silk-training-cache 1";

std::string FileStem(const std::string& path) {
  std::string name = fs::path(path).filename().string();
  if (name.size() > 4) {
    std::string extension = name.substr(name.size() - 4);
    std::transform(extension.begin(), extension.end(), extension.begin(), ::tolower);
    if (extension == ".bvh") name.resize(name.size() - 4);
  }
  return name;
}

std::string FeatureOptionsKey(const DataOptions& options) {
  return std::string(kCacheVersion) + "|pose_space=" + ToString(options.pose_space);
}

// `trained`: nullptr for the first file; a file of another skeleton is retargeted onto
// `target_of()` (at its frame rate), a file of the same one is read as it is.
FeatureClip FeaturesOfBvh(const std::string& path, const std::string& bytes,
                          const Skeleton* trained,
                          const std::function<const TrainingSkeleton*()>& target_of) {
  Motion motion = ParseBvh(bytes, path);
  if (motion.frame_count < 1) throw Error(path + ": the BVH has no frames");
  CheckUtf8Names(motion.skeleton, path);  // the cache and the model file store them as JSON
  FeatureClip clip;
  if (trained && !SameJointTree(motion.skeleton, *trained)) {
    const TrainingSkeleton* target = target_of();
    try {
      if (!(motion.fps() >= kMinFramesPerSecond))
        throw Error(std::to_string(motion.fps()) + " fps is below the " +
                    std::to_string(static_cast<int>(kMinFramesPerSecond)) + " fps silk works with");
      const Retargeter retargeter(ProfileOfMotion(motion, FindJointMap(motion)), target->profile);
      motion = RetargetMotion(ResampleMotion(motion, target->fps), retargeter);
    } catch (const Error& e) {
      throw Error(path + ": retargeting onto the skeleton being trained: " + e.what());
    }
    clip.header.skeleton = motion.skeleton;
    clip.header.frame_time = motion.frame_time;
    clip.header.rig = target->rig;
    clip.header.frame_count = motion.frame_count;
    clip.poses = PosesOf(motion, clip.header.rig);
    return clip;
  }
  clip.header.skeleton = motion.skeleton;
  clip.header.frame_time = motion.frame_time;
  try {
    clip.header.rig = DetectFeatureRig(motion);
  } catch (const Error& e) {
    throw Error(path + ": " + e.what());
  }
  clip.header.frame_count = motion.frame_count;
  clip.poses = PosesOf(motion, clip.header.rig);
  return clip;
}

}  // namespace

// ---- File selection ----

std::vector<std::string> SelectBvhFiles(const std::vector<std::string>& paths,
                                        const std::vector<int>& subjects) {
  std::vector<std::string> candidates;
  std::set<std::string> seen;
  for (const std::string& path : paths) {
    std::error_code error;
    std::vector<std::string> found;
    if (fs::is_directory(path, error)) {
      for (const auto& entry : fs::directory_iterator(path, error)) {
        if (!entry.is_regular_file(error)) continue;
        std::string extension = entry.path().extension().string();
        std::transform(extension.begin(), extension.end(), extension.begin(), ::tolower);
        if (extension == ".bvh") found.push_back(entry.path().string());
      }
      if (error) throw Error("cannot list " + path + ": " + error.message());
      std::sort(found.begin(), found.end());
    } else if (fs::is_regular_file(path, error)) {
      found.push_back(path);
    } else {
      throw Error(path + ": no such file or folder");
    }
    for (const std::string& file : found)
      if (seen.insert(file).second) candidates.push_back(file);
  }
  std::vector<std::string> selected;
  for (const std::string& file : candidates) {
    if (subjects.empty()) {
      selected.push_back(file);
    } else if (std::find(subjects.begin(), subjects.end(),
                         SubjectOfFileName(fs::path(file).filename().string())) != subjects.end()) {
      selected.push_back(file);
    }
  }
  if (selected.empty()) {
    std::string where;
    for (const std::string& path : paths) where += (where.empty() ? "" : ", ") + path;
    throw Error("no BVH files" +
                (subjects.empty() ? std::string() : " of subjects " + FormatSubjectList(subjects)) +
                " in " + (where.empty() ? std::string("(no folder given)") : where));
  }
  return selected;
}

// ---- Corpus ----

namespace {

// LoadTrainingCorpus's work once the cache folder exists.
// A key of a rig profile's numbers (what retargeting onto it depends on).
uint64_t ProfileKey(const RigProfile& profile) {
  uint64_t key = Fnv1a64("rig-profile", 11);
  for (const std::vector<Mat3>* part : {&profile.anatomical, &profile.neutral_rotation})
    for (const Mat3& m : *part) key = Fnv1a64(m.data(), sizeof(double) * 9, key);
  for (const Vec3& v : profile.bone) key = Fnv1a64(v.data(), sizeof(double) * 3, key);
  key = Fnv1a64(&profile.leg_length, sizeof(double), key);
  key = Fnv1a64(&profile.floor, sizeof(double), key);
  return Fnv1a64(profile.to_y_up.data(), sizeof(double) * 9, key);
}

TrainingCorpus LoadTakes(const std::vector<std::string>& bvh_files, const std::string& cache_dir,
                         const DataOptions& options, CorpusLoadStats* stats,
                         const TrainingSkeleton* onto) {
  const auto started = std::chrono::steady_clock::now();
  const std::string options_key = FeatureOptionsKey(options);
  CorpusLoadStats counts;
  TrainingCorpus corpus;
  double first_frame_time = 0;
  uint64_t first_key = 0;  // of the first file's bytes: a retargeted file's entry depends on it
  std::unique_ptr<TrainingSkeleton> target;  // profiled from the first file when first needed
  const uint64_t onto_key = onto ? ProfileKey(onto->profile) : 0;
  auto target_of_first = [&]() -> const TrainingSkeleton* {
    if (onto) return onto;
    if (corpus.takes.empty()) return nullptr;
    if (!target)
      target = std::make_unique<TrainingSkeleton>(TrainingSkeletonOfFile(corpus.takes.front().path));
    return target.get();
  };
  for (const std::string& path : bvh_files) {
    const std::string bytes = ReadWholeFile(path);
    const std::string name = FileStem(path);
    uint64_t key = Fnv1a64(bytes.data(), bytes.size());
    if (corpus.takes.empty()) first_key = key;
    key = Fnv1a64(options_key.data(), options_key.size(), key);
    if (onto)
      key = Fnv1a64(&onto_key, sizeof(onto_key), key);
    else if (!corpus.takes.empty())
      key = Fnv1a64(&first_key, sizeof(first_key), key);
    const std::string cache_path =
        cache_dir.empty()
            ? std::string()
            : (fs::path(cache_dir) / (name + "." + Hex64(key) + ".silkfeat")).string();

    FeatureClip clip;
    bool cached = false;
    std::error_code error;
    if (!cache_path.empty() && fs::exists(cache_path, error)) {
      try {
        clip = ParseFeatureStream(ReadWholeFile(cache_path), cache_path);
        cached = true;
      } catch (const Error& e) {
        std::cerr << "warning: ignoring damaged cache entry (" << e.what() << "), re-reading "
                  << path << "\n";
      }
    }
    if (cached) {
      ++counts.from_cache;
    } else {
      const Skeleton* trained = onto                  ? &onto->skeleton
                                : corpus.takes.empty() ? nullptr
                                                       : &corpus.skeleton;
      FeatureClip fresh = FeaturesOfBvh(path, bytes, trained, target_of_first);
      std::string stream = FormatFeatureStream(fresh);
      if (!cache_path.empty()) WriteFileAtomically(cache_path, stream);
      // Read back through the same code as a cache hit: float32 values either way.
      clip = ParseFeatureStream(stream, path);
      ++counts.parsed;
    }
    ++counts.files;

    if (corpus.takes.empty()) {
      corpus.skeleton = clip.header.skeleton;
      corpus.rig = clip.header.rig;
      first_frame_time = clip.header.frame_time;
    } else {
      const std::string& first = corpus.takes.front().path;
      const std::string mismatch =
          SkeletonMismatch(path, clip.header.skeleton, first, corpus.skeleton);
      if (!mismatch.empty()) throw Error(mismatch);
      const FeatureRig& rig = clip.header.rig;
      if (rig.pelvis != corpus.rig.pelvis || rig.forward != corpus.rig.forward) {
        throw Error(path + ": pelvis '" + clip.header.skeleton.joints[rig.pelvis].name +
                    "' forward " + FormatForwardAxis(rig.forward) + " detected, but " + first +
                    " has '" + corpus.skeleton.joints[corpus.rig.pelvis].name + "' forward " +
                    FormatForwardAxis(corpus.rig.forward));
      }
      // The one same-rate rule (dataio/retarget.h): a retargeted take has the model's 30 fps
      // where LaFAN1's files print 0.033333 s.
      if (FramesPerFrame(1.0 / clip.header.frame_time, 1.0 / first_frame_time) != 1.0) {
        throw Error(path + " has " + std::to_string(1.0 / clip.header.frame_time) + " fps but " +
                    first + " has " + std::to_string(1.0 / first_frame_time) +
                    " fps: resample to one frame rate");
      }
    }
    Take take;
    take.path = path;
    take.name = name;
    const int subject = SubjectOfFileName(fs::path(path).filename().string());
    if (subject >= 0) take.subject = subject;
    take.fps = 1.0 / clip.header.frame_time;
    take.rig = clip.header.rig;
    take.poses = std::move(clip.poses);
    corpus.takes.push_back(std::move(take));
  }
  counts.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  if (stats) *stats = counts;
  return corpus;
}

}  // namespace

TrainingSkeleton TrainingSkeletonOfFile(const std::string& path) {
  const Motion motion = ReadBvhFile(path);
  TrainingSkeleton skeleton;
  skeleton.skeleton = motion.skeleton;
  skeleton.fps = motion.fps();
  try {
    skeleton.rig = DetectFeatureRig(motion);
    skeleton.profile = ProfileOfMotion(motion, FindJointMap(motion));
  } catch (const Error& e) {
    throw Error(path + " (the skeleton being trained): " + e.what());
  }
  return skeleton;
}

TrainingCorpus LoadTrainingCorpus(const std::vector<std::string>& bvh_files,
                                  const std::string& cache_dir, const DataOptions& options,
                                  CorpusLoadStats* stats, const TrainingSkeleton* onto) {
  CheckDataOptions(options);
  if (bvh_files.empty()) throw Error("no BVH files to load");
  bool created_cache_dir = false;
  if (!cache_dir.empty()) {
    std::error_code error;
    created_cache_dir = fs::create_directories(cache_dir, error);
    if (error) throw Error("cannot create cache folder " + cache_dir + ": " + error.message());
  }
  try {
    return LoadTakes(bvh_files, cache_dir, options, stats, onto);
  } catch (...) {
    // A failed first run leaves no empty M.cache/ behind. A folder holding entries stays: they
    // are valid features, reused by the next run (fs::remove leaves a non-empty folder alone).
    std::error_code ignored;
    if (created_cache_dir) fs::remove(cache_dir, ignored);
    throw;
  }
}

// ---- Split and windows ----

TakeSplit SplitTakes(const TrainingCorpus& corpus,
                     const std::optional<std::vector<std::string>>& validation_names) {
  const int count = static_cast<int>(corpus.takes.size());
  std::set<int> held_out;
  auto index_of = [&](const std::string& name) {
    for (int t = 0; t < count; ++t) {
      if (corpus.takes[t].name == name) return t;
    }
    return -1;
  };
  if (validation_names) {
    for (const std::string& name : *validation_names) {
      int t = index_of(name);
      if (t < 0) {
        throw Error("validation take '" + name + "' is not among the training files");
      }
      held_out.insert(t);
    }
  } else {
    for (const std::string& name : kDefaultValidationTakes) {
      int t = index_of(name);
      if (t >= 0) held_out.insert(t);
    }
    if (held_out.empty() && count >= 2) held_out.insert(count - 1);
  }
  TakeSplit split;
  for (int t = 0; t < count; ++t) (held_out.count(t) ? split.validation : split.train).push_back(t);
  if (split.train.empty()) {
    throw Error("no training take left after holding out the validation takes");
  }
  return split;
}

int TrainingWindowCount(int frame_count, int offset, int length) {
  if (offset < 1) throw Error("window offset must be at least 1");
  if (length < 1) throw Error("window length must be at least 1");
  return frame_count < length ? 0 : (frame_count - length) / offset + 1;
}

std::vector<WindowRef> MakeWindows(const TrainingCorpus& corpus, const std::vector<int>& takes,
                                   int offset, int length) {
  std::vector<WindowRef> windows;
  for (int t : takes) {
    const int frames = static_cast<int>(corpus.takes.at(t).poses.rows());
    const int n = TrainingWindowCount(frames, offset, length);
    for (int w = 0; w < n; ++w) windows.push_back({t, w * offset});
  }
  return windows;
}

namespace {

// The velocity rows of one take: row g = VelocityOf(pose g, pose g + 1). A window's
// canonicalisation moves only the ground frames of its poses, all alike, and VelocityOf is
// relative to the first pose's ground frame, so these are every window's velocities (equal up
// to rounding): ComputeNormalisation computes them once per take instead of once per window that
// holds the frame (8 windows at the default offset 5; they were 70 % of a short training's time).
struct TakeVelocities {
  int take = -1;
  int width = 0;
  std::vector<double> rows;
  const double* Row(int g) const { return rows.data() + static_cast<size_t>(g) * width; }
};

void ComputeTakeVelocities(const TrainingCorpus& corpus, int t, TakeVelocities* out) {
  const Take& take = corpus.takes.at(t);
  const int joints = corpus.skeleton.joint_count();
  const int frames = static_cast<int>(take.poses.rows());
  out->take = t;
  out->width = InputSize(joints) - PoseSize(joints);
  out->rows.resize(static_cast<size_t>(std::max(0, frames - 1)) * out->width);
  for (int g = 0; g + 1 < frames; ++g) {
    VelocityOf(take.poses.row(g).data(), take.poses.row(g + 1).data(), joints, take.fps,
               out->rows.data() + static_cast<size_t>(g) * out->width);
  }
}

// WindowFeaturesOf, with the velocity rows of the window's take when `take_velocities` is given.
WindowFeatures FeaturesOfWindow(const TrainingCorpus& corpus, const WindowRef& window,
                                const DataOptions& options, const TakeVelocities* take_velocities) {
  const Take& take = corpus.takes.at(window.take);
  const int joints = corpus.skeleton.joint_count();
  const int pose_size = PoseSize(joints);
  const int window_length = WindowLengthFor(options.max_missing);
  if (window.start < 0 || window.start + window_length > take.poses.rows()) {
    throw Error(take.path + ": window at frame " + std::to_string(window.start) +
                " runs past the take's " + std::to_string(take.poses.rows()) + " frames");
  }
  const bool velocities = options.velocity != VelocityMode::kNone;
  const int first = window.start > 0 ? window.start - 1 : 0;
  const int rows = window.start + window_length - first;
  PoseMatrix block = take.poses.middleRows(first, rows);
  CanonicalisePoses(block.data(), rows, joints, window.start + kAnchorFrame - first);

  WindowFeatures features;
  features.frames = WindowFeatureFramesFor(options.max_missing);
  features.d_in = InputValueCount(joints, options);
  features.d_out = OutputFeatureCount(joints, options);
  features.inputs.resize(static_cast<size_t>(features.frames) * features.d_in);
  features.outputs.resize(static_cast<size_t>(features.frames) * features.d_out);
  for (int t = 0; t < features.frames; ++t) {
    const int row = window.start + t - first;
    const double* pose = block.row(row).data();
    double* input = features.inputs.data() + static_cast<size_t>(t) * features.d_in;
    std::copy(pose, pose + pose_size, input);
    double* output = features.outputs.data() + static_cast<size_t>(t) * features.d_out;
    std::copy(pose, pose + pose_size, output);
    if (!velocities) continue;
    int a, b;
    if (t < kContextFrames) {
      a = row > 0 ? row - 1 : row;  // row 0 only when the window starts the take: (0, 1)
      b = row > 0 ? row : row + 1;
    } else {
      a = row;
      b = row + 1;
    }
    if (take_velocities) {
      const double* v = take_velocities->Row(first + a);  // the pair (first + a, first + a + 1)
      std::copy(v, v + take_velocities->width, input + pose_size);
    } else {
      VelocityOf(block.row(a).data(), block.row(b).data(), joints, take.fps, input + pose_size);
    }
    if (options.velocity == VelocityMode::kFull) {
      std::copy(input + pose_size, input + 2 * pose_size, output + pose_size);
    }
  }
  if (options.pose_space == PoseSpace::kLocal) {
    // Velocities above came from the root-space poses; only the pose part changes.
    const std::vector<int> parents = JointParents(corpus.skeleton);
    for (int t = 0; t < features.frames; ++t) {
      double* input = features.inputs.data() + static_cast<size_t>(t) * features.d_in;
      LocalPoseOfRootPose(input, parents, input);
      std::copy(input, input + pose_size,
                features.outputs.data() + static_cast<size_t>(t) * features.d_out);
    }
  }
  return features;
}

}  // namespace

WindowFeatures WindowFeaturesOf(const TrainingCorpus& corpus, const WindowRef& window,
                                const DataOptions& options) {
  return FeaturesOfWindow(corpus, window, options, nullptr);
}

// ---- Normalisation ----

Normalisation ComputeNormalisation(const TrainingCorpus& corpus,
                                   const std::vector<WindowRef>& windows,
                                   const DataOptions& options) {
  CheckDataOptions(options);
  if (windows.empty()) throw Error("no training windows to compute normalisation statistics");
  const int joints = corpus.skeleton.joint_count();
  const int d_in = InputValueCount(joints, options);
  const int d_out = OutputFeatureCount(joints, options);
  // Sums of (x - shift), shift = the first sample, so large offsets do not cost precision.
  struct Moments {
    std::vector<double> shift, sum, sum_squares;
    void Add(const double* x, int n) {
      if (shift.empty()) {
        shift.assign(x, x + n);
        sum.assign(n, 0.0);
        sum_squares.assign(n, 0.0);
      }
      for (int i = 0; i < n; ++i) {
        const double d = x[i] - shift[i];
        sum[i] += d;
        sum_squares[i] += d * d;
      }
    }
    void Finish(double count, std::vector<double>* mean, std::vector<double>* std_dev) const {
      const size_t n = shift.size();
      mean->resize(n);
      std_dev->resize(n);
      for (size_t i = 0; i < n; ++i) {
        const double m = sum[i] / count;
        const double variance = std::max(0.0, sum_squares[i] / count - m * m);
        (*mean)[i] = shift[i] + m;
        const double s = std::sqrt(variance);
        (*std_dev)[i] = s < kMinStd ? 1.0 : s;
      }
    }
  };
  Moments inputs, outputs;
  double samples = 0;
  const bool velocities = options.velocity != VelocityMode::kNone;
  TakeVelocities take_velocities;  // of the last window's take (windows come take by take)
  for (const WindowRef& window : windows) {
    if (velocities && take_velocities.take != window.take)
      ComputeTakeVelocities(corpus, window.take, &take_velocities);
    WindowFeatures features =
        FeaturesOfWindow(corpus, window, options, velocities ? &take_velocities : nullptr);
    for (int t = 0; t < features.frames; ++t) {
      inputs.Add(features.inputs.data() + static_cast<size_t>(t) * d_in, d_in);
      outputs.Add(features.outputs.data() + static_cast<size_t>(t) * d_out, d_out);
      samples += 1;
    }
  }
  Normalisation norm;
  inputs.Finish(samples, &norm.input_mean, &norm.input_std);
  outputs.Finish(samples, &norm.output_mean, &norm.output_std);
  ExtendNormalisationForMask(joints, options, &norm);
  return norm;
}

// ---- Batches ----

Batch MakeBatch(const TrainingCorpus& corpus, const std::vector<WindowRef>& windows, int missing,
                const Normalisation& norm, const DataOptions& options,
                const std::vector<WindowControl>* controls) {
  CheckDataOptions(options);
  if (missing < 1 || missing > options.max_missing) {
    throw Error("missing length " + std::to_string(missing) + " is outside 1.." +
                std::to_string(options.max_missing));
  }
  if (controls && controls->size() != windows.size())
    throw Error("MakeBatch: " + std::to_string(controls->size()) + " window controls for " +
                std::to_string(windows.size()) + " windows");
  const int joints = corpus.skeleton.joint_count();
  Batch batch;
  batch.batch = static_cast<int>(windows.size());
  batch.missing = missing;
  batch.frames = kContextFrames + missing + 1;
  batch.d_in = InputFeatureCount(joints, options);
  batch.d_out = OutputFeatureCount(joints, options);
  const int values = InputValueCount(joints, options);
  if (static_cast<int>(norm.input_mean.size()) != batch.d_in ||
      static_cast<int>(norm.input_std.size()) != batch.d_in ||
      static_cast<int>(norm.output_mean.size()) != batch.d_out ||
      static_cast<int>(norm.output_std.size()) != batch.d_out) {
    throw Error("normalisation statistics have the wrong sizes for d_in " +
                std::to_string(batch.d_in) + " / d_out " + std::to_string(batch.d_out));
  }
  batch.inputs.assign(static_cast<size_t>(batch.batch) * batch.frames * batch.d_in, 0.0f);
  batch.outputs.assign(static_cast<size_t>(batch.batch) * batch.frames * batch.d_out, 0.0f);
  for (int b = 0; b < batch.batch; ++b) {
    WindowFeatures features = WindowFeaturesOf(corpus, windows[b], options);
    if (options.fill == MissingFill::kSlerp) {
      // The missing rows of the input become the interpolation between the start keyframe and
      // the target (both canonical); z-scored below like every other input row.
      const std::vector<double> filled = SlerpMissingInputs(
          features.inputs.data() + static_cast<size_t>(kAnchorFrame) * values,
          features.inputs.data() + static_cast<size_t>(kContextFrames + missing) * values,
          JointParents(corpus.skeleton), missing, corpus.takes.at(windows[b].take).fps, options);
      std::copy(filled.begin(), filled.end(),
                features.inputs.begin() + static_cast<size_t>(kContextFrames) * values);
    }
    const WindowControl* control = controls ? &(*controls)[b] : nullptr;
    for (int t = 0; t < batch.frames; ++t) {
      const size_t row = static_cast<size_t>(b) * batch.frames + t;
      const double* out = features.outputs.data() + static_cast<size_t>(t) * batch.d_out;
      float* out_row = batch.outputs.data() + row * batch.d_out;
      for (int i = 0; i < batch.d_out; ++i) {
        out_row[i] = static_cast<float>((out[i] - norm.output_mean[i]) / norm.output_std[i]);
      }
      const bool is_missing = t >= kContextFrames && t < kContextFrames + missing;
      RowKnown known = RowKnown::kAll;  // context, target, and the --fill slerp rows
      if (is_missing && options.fill == MissingFill::kZeros) {
        known = RowKnown::kNone;  // zero when normalised
        if (control) {
          const int m = t - kContextFrames;
          if (std::find(control->keys.begin(), control->keys.end(), m) != control->keys.end())
            known = RowKnown::kKey;
          else if (control->root)
            known = RowKnown::kRootOnly;
        }
      }
      WriteInputRow(features.inputs.data() + static_cast<size_t>(t) * values, known, joints, norm,
                    options, batch.inputs.data() + row * batch.d_in);
    }
  }
  return batch;
}

std::vector<WindowControl> DrawWindowControls(uint64_t seed, int64_t step, int count, int missing,
                                              double extra_keys, double known_root) {
  // Its own generator per step (not the gap-length one): a resumed run draws the same controls
  // without any state in the resume file.
  std::mt19937_64 rng(seed * 0xD1B54A32D192ED03ULL +
                      static_cast<uint64_t>(step) * 0x9E3779B97F4A7C15ULL + 0x5EED);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::vector<WindowControl> controls(count);
  for (WindowControl& control : controls) {
    // Both draws always happen, so that one probability does not change the other's windows.
    const double key_draw = uniform(rng);
    const double root_draw = uniform(rng);
    const int key_count = std::uniform_int_distribution<int>(1, 3)(rng);
    std::vector<int> frames(missing);
    for (int m = 0; m < missing; ++m) frames[m] = m;
    for (int k = 0; k < std::min(key_count, missing); ++k) {
      const int j = k + static_cast<int>(rng() % static_cast<uint64_t>(missing - k));
      std::swap(frames[k], frames[j]);
    }
    if (key_draw < extra_keys) {
      control.keys.assign(frames.begin(), frames.begin() + std::min(key_count, missing));
      std::sort(control.keys.begin(), control.keys.end());
    }
    control.root = root_draw < known_root;
  }
  return controls;
}

GapDraw ParseGapDraw(const std::string& text) {
  if (text == "uniform") return GapDraw::kUniform;
  if (text == "inverse") return GapDraw::kInverse;
  throw Error("--gap-draw '" + text + "': expected uniform or inverse");
}

const char* GapDrawName(GapDraw draw) { return draw == GapDraw::kUniform ? "uniform" : "inverse"; }

int DrawMissingLength(std::mt19937_64& rng, int max_missing, GapDraw draw) {
  if (draw == GapDraw::kUniform)
    return std::uniform_int_distribution<int>(kMinMissing, max_missing)(rng);
  // One 53-bit uniform in [0, sum of 1/M) walked through the cumulative weights: the same
  // lengths from the same generator with any standard library (its distributions may differ).
  double total = 0;
  for (int m = kMinMissing; m <= max_missing; ++m) total += 1.0 / m;
  const double u = static_cast<double>(rng() >> 11) * 0x1p-53 * total;
  double cumulative = 0;
  for (int m = kMinMissing; m < max_missing; ++m) {
    cumulative += 1.0 / m;
    if (u < cumulative) return m;
  }
  return max_missing;
}

WindowSampler::WindowSampler(std::vector<WindowRef> windows, uint64_t seed)
    : windows_(std::move(windows)), seed_(seed) {
  Permute();
}

void WindowSampler::Permute() {
  order_.resize(windows_.size());
  for (size_t i = 0; i < order_.size(); ++i) order_[i] = i;
  // Fisher-Yates by hand: std::shuffle's algorithm differs between standard libraries.
  std::mt19937_64 rng(seed_ + epoch_ * 0x9e3779b97f4a7c15ULL);
  for (size_t i = order_.size(); i > 1; --i) {
    size_t j = rng() % i;
    std::swap(order_[i - 1], order_[j]);
  }
}

std::vector<WindowRef> WindowSampler::Next(int batch_size) {
  if (windows_.empty()) throw Error("no windows to sample batches from");
  std::vector<WindowRef> batch;
  batch.reserve(batch_size);
  for (int i = 0; i < batch_size; ++i) {
    if (index_ == windows_.size()) {
      ++epoch_;
      index_ = 0;
      Permute();
    }
    batch.push_back(windows_[order_[index_++]]);
  }
  return batch;
}

void WindowSampler::Seek(const Position& position) {
  if (position.index > windows_.size()) {
    throw Error("data position " + std::to_string(position.index) + " is past the " +
                std::to_string(windows_.size()) + " windows of an epoch");
  }
  epoch_ = position.epoch;
  index_ = position.index;
  Permute();
}

}  // namespace silk
