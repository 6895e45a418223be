#include "lib/eval/lafan1.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <optional>
#include <set>
#include <string>
#include <system_error>

#include "dataio/bvh.h"
#include "dataio/features.h"
#include "lib/util/error.h"
#include "lib/windows/contacts.h"

namespace silk {

namespace {

void CheckSingleRoot(const Skeleton& skeleton, const std::string& path) {
  if (skeleton.joint_count() == 0) throw Error(path + ": the skeleton has no joints");
  for (int j = 1; j < skeleton.joint_count(); ++j) {
    if (skeleton.joints[j].parent < 0) {
      throw Error(path + ": joint '" + skeleton.joints[j].name +
                  "' is a second ROOT; the benchmark needs a single root");
    }
  }
}

}  // namespace

void LocalClip::Resize(int frames, int joints) {
  frame_count = frames;
  joint_count = joints;
  rotations.assign(static_cast<size_t>(frames) * joints, Quat::Identity());
  root_positions.assign(frames, Vec3::Zero());
}

GlobalClip ForwardKinematics(const BenchmarkSkeleton& skeleton, const LocalClip& local, int first,
                             int count) {
  const int joints = skeleton.joint_count();
  if (local.joint_count != joints || static_cast<int>(skeleton.offsets.size()) != joints) {
    throw Error("benchmark FK: clip has " + std::to_string(local.joint_count) +
                " joints, skeleton has " + std::to_string(joints));
  }
  if (first < 0 || count < 0 || first + count > local.frame_count) {
    throw Error("benchmark FK: frames " + std::to_string(first) + ".." +
                std::to_string(first + count - 1) + " are outside the clip of " +
                std::to_string(local.frame_count) + " frames");
  }
  GlobalClip global;
  global.joint_count = joints;
  global.frame_count = count;
  global.rotations.resize(static_cast<size_t>(count) * joints);
  global.positions.resize(static_cast<size_t>(count) * joints);
  for (int f = 0; f < count; ++f) {
    Quat* rot = global.rotations.data() + static_cast<size_t>(f) * joints;
    Vec3* pos = global.positions.data() + static_cast<size_t>(f) * joints;
    for (int j = 0; j < joints; ++j) {
      const Quat& q = local.rotation(first + f, j);
      const int parent = skeleton.parents[j];
      if (parent < 0) {
        rot[j] = q;
        pos[j] = j == 0 ? local.root_positions[first + f] : skeleton.offsets[j];
      } else {
        rot[j] = rot[parent] * q;
        pos[j] = pos[parent] + rot[parent] * skeleton.offsets[j];
      }
    }
  }
  return global;
}

std::vector<std::string> SelectBenchmarkFiles(const std::vector<std::string>& folders,
                                              const std::vector<int>& subjects) {
  namespace fs = std::filesystem;
  std::vector<fs::path> files;
  for (const std::string& folder : folders) {
    std::error_code error;
    fs::directory_iterator it(folder, error);
    if (error) throw Error(folder + ": cannot read the folder (" + error.message() + ")");
    for (const fs::directory_entry& entry : it) {
      const fs::path& path = entry.path();
      if (path.extension() != ".bvh" || !entry.is_regular_file()) continue;
      const int subject = SubjectOfFileName(path.filename().string());
      if (std::find(subjects.begin(), subjects.end(), subject) != subjects.end()) {
        files.push_back(path);
      }
    }
  }
  std::sort(files.begin(), files.end(), [](const fs::path& a, const fs::path& b) {
    const std::string na = a.filename().string(), nb = b.filename().string();
    return na != nb ? na < nb : a.string() < b.string();
  });
  std::vector<std::string> out;
  for (const fs::path& p : files) out.push_back(p.string());
  return out;
}

int WindowCount(int frames, int window, int offset) {
  if (window <= 0 || offset <= 0) throw Error("window and offset must be positive");
  return frames > window ? (frames - window - 1) / offset + 1 : 0;
}

std::vector<int> WindowStarts(int frames, int window, int offset) {
  std::vector<int> starts;
  const int count = WindowCount(frames, window, offset);
  for (int i = 0; i < count; ++i) starts.push_back(i * offset);
  return starts;
}

void MakeSignsContinuous(LocalClip* clip) {
  for (int t = 1; t < clip->frame_count; ++t) {
    for (int j = 0; j < clip->joint_count; ++j) {
      Quat& q = clip->rotation(t, j);
      if (clip->rotation(t - 1, j).coeffs().dot(q.coeffs()) < 0.0) q.coeffs() = -q.coeffs();
    }
  }
}

BenchmarkClip BenchmarkClipOfMotion(const Motion& motion, const std::string& path) {
  const Skeleton& skeleton = motion.skeleton;
  CheckSingleRoot(skeleton, path);
  const int joints = skeleton.joint_count();
  if (motion.frame_count <= 0) throw Error(path + ": the motion has no frames");
  BenchmarkClip clip;
  clip.path = path;
  clip.skeleton = skeleton;
  clip.local.Resize(motion.frame_count, joints);
  std::vector<std::vector<int>> orders(joints);
  for (int j = 0; j < joints; ++j) orders[j] = skeleton.rotation_order(j);
  std::vector<Vec3> frame0_translation(joints);
  double angles[8];
  for (int f = 0; f < motion.frame_count; ++f) {
    const double* value = motion.frame(f);
    for (int j = 0; j < joints; ++j) {
      const Joint& joint = skeleton.joints[j];
      Vec3 translation = joint.offset;
      int angle_count = 0;
      for (const Channel& channel : joint.channels) {
        if (!std::isfinite(*value)) {
          throw Error(path + ": frame " + std::to_string(f) + " has a non-finite value");
        }
        if (channel.is_rotation) {
          if (angle_count < 8) angles[angle_count] = *value;
          ++angle_count;
        } else {
          translation[channel.axis] = *value;
        }
        ++value;
      }
      if (angle_count > 8)
        throw Error(path + ": joint '" + joint.name + "' has too many rotations");
      clip.local.rotation(f, j) = EulerToQuat(orders[j], angles);
      if (j == 0) clip.local.root_positions[f] = translation;
      if (f == 0) frame0_translation[j] = translation;
    }
  }
  MakeSignsContinuous(&clip.local);
  clip.fk_skeleton.offsets = frame0_translation;
  clip.fk_skeleton.parents.resize(joints);
  for (int j = 0; j < joints; ++j) clip.fk_skeleton.parents[j] = skeleton.joints[j].parent;
  return clip;
}

BenchmarkClip LoadBenchmarkClip(const std::string& path) {
  return BenchmarkClipOfMotion(ReadBvhFile(path), path);
}

Quat FacingYaw(const Quat& root_rotation, const ForwardAxis& forward) {
  Vec3 f = root_rotation * (forward.sign * Vec3::Unit(forward.axis));
  f.y() = 0.0;
  const double length = f.norm();
  if (length < 1e-6) return Quat::Identity();
  f /= length + 1e-8;
  // quat_between(+X, f) = (|a||b| + a.b, a x b), normalised.
  const Vec3 a = Vec3::UnitX();
  const Vec3 axis = a.cross(f);
  Quat yaw(std::sqrt(a.squaredNorm() * f.squaredNorm()) + a.dot(f), axis.x(), axis.y(), axis.z());
  if (yaw.norm() < 1e-9) return Quat(0.0, 0.0, 1.0, 0.0);  // f = -X: half turn about Y
  return yaw.normalized();
}

bool FacingDefined(const Quat& root_rotation, const ForwardAxis& forward) {
  return FacingDefined(Vec3(root_rotation * Vec3::Unit(forward.axis)));
}

void CanonicaliseWindow(LocalClip* window, const ForwardAxis& forward, int facing_frame) {
  if (facing_frame < 0 || facing_frame >= window->frame_count) {
    throw Error("canonicalise: facing frame " + std::to_string(facing_frame) +
                " is outside the window of " + std::to_string(window->frame_count) + " frames");
  }
  double mean_x = 0.0, mean_z = 0.0;
  for (const Vec3& p : window->root_positions) {
    mean_x += p.x();
    mean_z += p.z();
  }
  mean_x /= window->frame_count;
  mean_z /= window->frame_count;
  for (Vec3& p : window->root_positions) {
    p.x() -= mean_x;
    p.z() -= mean_z;
  }
  const Quat inverse_yaw = FacingYaw(window->rotation(facing_frame, 0), forward).conjugate();
  for (int f = 0; f < window->frame_count; ++f) {
    window->rotation(f, 0) = inverse_yaw * window->rotation(f, 0);
    window->root_positions[f] = inverse_yaw * window->root_positions[f];
  }
}

BenchmarkWindow CutWindow(const BenchmarkClip& clip, int start, int length,
                          const ForwardAxis& forward, int facing_frame) {
  if (start < 0 || length <= 0 || start + length > clip.local.frame_count) {
    throw Error(clip.path + ": window " + std::to_string(start) + "+" + std::to_string(length) +
                " is outside the clip of " + std::to_string(clip.local.frame_count) + " frames");
  }
  BenchmarkWindow window;
  window.file = std::filesystem::path(clip.path).filename().string();
  window.start = start;
  const int joints = clip.local.joint_count;
  window.local.joint_count = joints;
  window.local.frame_count = length;
  window.local.rotations.assign(
      clip.local.rotations.begin() + static_cast<ptrdiff_t>(start) * joints,
      clip.local.rotations.begin() + static_cast<ptrdiff_t>(start + length) * joints);
  window.local.root_positions.assign(clip.local.root_positions.begin() + start,
                                     clip.local.root_positions.begin() + start + length);
  CanonicaliseWindow(&window.local, forward, facing_frame);
  return window;
}

BenchmarkStatsAccumulator::BenchmarkStatsAccumulator(int window, int offset,
                                                     const ForwardAxis& forward, int facing_frame)
    : window_(window), offset_(offset), facing_frame_(facing_frame), forward_(forward) {}

void BenchmarkStatsAccumulator::Add(const BenchmarkClip& clip) {
  for (int start : WindowStarts(clip.local.frame_count, window_, offset_)) {
    if (stats_.window_count == 0) {
      stats_.skeleton = clip.fk_skeleton;
      first_skeleton_ = clip.skeleton;
      first_path_ = clip.path;
      sum_.assign(3 * stats_.skeleton.joint_count(), 0.0);
      sum_sq_ = sum_;
    } else {
      const std::string mismatch =
          SkeletonMismatch(clip.path, clip.skeleton, first_path_, first_skeleton_);
      if (!mismatch.empty()) throw Error(mismatch);
    }
    const BenchmarkWindow w = CutWindow(clip, start, window_, forward_, facing_frame_);
    const GlobalClip global = ForwardKinematics(stats_.skeleton, w.local, 0, window_);
    for (int f = 0; f < window_; ++f) {
      for (int j = 0; j < global.joint_count; ++j) {
        const Vec3& p = global.position(f, j);
        for (int a = 0; a < 3; ++a) {
          sum_[3 * j + a] += p[a];
          sum_sq_[3 * j + a] += p[a] * p[a];
        }
      }
    }
    ++stats_.window_count;
    stats_.frame_count += window_;
  }
}

BenchmarkStats BenchmarkStatsAccumulator::Finish() const {
  if (stats_.window_count == 0) {
    throw Error("benchmark statistics: no training window of " + std::to_string(window_) +
                " frames");
  }
  BenchmarkStats stats = stats_;
  const double count = static_cast<double>(stats.frame_count);
  stats.position_mean.resize(sum_.size());
  stats.position_std.resize(sum_.size());
  for (size_t c = 0; c < sum_.size(); ++c) {
    const double mean = sum_[c] / count;
    const double variance = std::max(0.0, sum_sq_[c] / count - mean * mean);
    stats.position_mean[c] = mean;
    stats.position_std[c] = std::sqrt(variance);
    if (!(stats.position_std[c] > 1e-9)) {
      throw Error("benchmark statistics: coordinate " + std::to_string(c) +
                  " of the global positions never varies over the training windows");
    }
  }
  return stats;
}

BenchmarkStats ComputeBenchmarkStats(const std::vector<const BenchmarkClip*>& clips, int window,
                                     int offset, const ForwardAxis& forward, int facing_frame) {
  BenchmarkStatsAccumulator accumulator(window, offset, forward, facing_frame);
  for (const BenchmarkClip* clip : clips) accumulator.Add(*clip);
  return accumulator.Finish();
}

Benchmark LoadBenchmark(const BenchmarkOptions& options) {
  if (options.folders.empty()) throw Error("benchmark: no data folder given");
  for (int s : options.train_subjects) {
    if (std::find(options.test_subjects.begin(), options.test_subjects.end(), s) !=
        options.test_subjects.end()) {
      throw Error("benchmark: subject " + std::to_string(s) + " is in both train and test sets");
    }
  }
  if (options.context <= 0 || options.context >= options.test_window ||
      options.context > options.stats_window) {
    throw Error("benchmark: context of " + std::to_string(options.context) +
                " frames does not fit the windows");
  }
  Benchmark benchmark;
  benchmark.context = options.context;
  benchmark.train_files = SelectBenchmarkFiles(options.folders, options.train_subjects);
  benchmark.test_files = SelectBenchmarkFiles(options.folders, options.test_subjects);
  std::string where;
  for (const std::string& f : options.folders) where += (where.empty() ? "" : ", ") + f;
  if (benchmark.train_files.empty()) {
    throw Error(where + ": no *.bvh file of training subjects " +
                FormatSubjectList(options.train_subjects));
  }
  if (benchmark.test_files.empty()) {
    throw Error(where + ": no *.bvh file of test subjects " +
                FormatSubjectList(options.test_subjects));
  }
  const int facing_frame = options.context - 1;
  const size_t total = benchmark.train_files.size() + benchmark.test_files.size();
  size_t done = 0;
  auto report = [&](const std::string& path) {
    ++done;
    if (options.progress) {
      options.progress("[" + std::to_string(done) + "/" + std::to_string(total) + "] " + path);
    }
  };

  // Train files only feed the running sums, so each is dropped after use.
  benchmark.forward = options.forward;
  std::optional<BenchmarkStatsAccumulator> accumulator;
  // Every file, train or test, has the joint tree of the first training file.
  const std::string& first_train = benchmark.train_files.front();
  Skeleton first_train_skeleton;
  for (const std::string& path : benchmark.train_files) {
    const Motion motion = ReadBvhFile(path);
    if (path == first_train) {
      first_train_skeleton = motion.skeleton;
    } else {
      const std::string mismatch =
          SkeletonMismatch(path, motion.skeleton, first_train, first_train_skeleton);
      if (!mismatch.empty()) throw Error(mismatch);
    }
    if (!accumulator) {
      if (options.detect_forward) {
        const FeatureRig rig = DetectFeatureRig(motion);
        if (rig.pelvis != 0) {
          throw Error(path + ": the detected pelvis is joint " + std::to_string(rig.pelvis) +
                      ", not the root; give the root's forward axis instead");
        }
        benchmark.forward = rig.forward;
      }
      accumulator.emplace(options.stats_window, options.stats_offset, benchmark.forward,
                          facing_frame);
    }
    accumulator->Add(BenchmarkClipOfMotion(motion, path));
    report(path);
  }
  benchmark.stats = accumulator->Finish();
  for (const std::string& path : benchmark.test_files) {
    const BenchmarkClip clip = LoadBenchmarkClip(path);
    const std::string mismatch =
        SkeletonMismatch(path, clip.skeleton, first_train, first_train_skeleton);
    if (!mismatch.empty()) throw Error(mismatch);
    if (benchmark.feet.empty()) benchmark.feet = FindFootJoints(clip.skeleton);
    for (int start :
         WindowStarts(clip.local.frame_count, options.test_window, options.test_offset)) {
      benchmark.windows.push_back(
          CutWindow(clip, start, options.test_window, benchmark.forward, facing_frame));
    }
    report(path);
  }
  if (benchmark.windows.empty()) {
    throw Error(where + ": the test files have no window of " +
                std::to_string(options.test_window) + " frames");
  }
  return benchmark;
}

}  // namespace silk
