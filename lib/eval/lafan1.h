#pragma once

// The LaFAN1 in-betweening benchmark data (../shared/spec/lafan1-benchmark.md, sections 1-2):
// file selection by subject, windows with the strict RMIB rule, per-window canonicalisation and
// the per-coordinate position statistics used by L2P. Everything in double precision.
//
// Quaternions are (w, x, y, z) Eigen::Quaterniond, Hamilton product, column vectors. A local
// rotation is the file's Euler triple applied in its own channel order (EulerToMatrix), turned
// into a quaternion; a sign-continuity pass over the whole file keeps dot(q[t-1], q[t]) >= 0
// per joint before any window is cut.

#include <functional>
#include <string>
#include <vector>

#include "dataio/features.h"
#include "dataio/rotation.h"
#include "dataio/skeleton.h"
#include "lib/windows/layout.h"
#include "lib/windows/subjects.h"

namespace silk {

// Local rotations of every joint and the root position, for a run of frames.
struct LocalClip {
  int joint_count = 0;
  int frame_count = 0;
  std::vector<Quat> rotations;       // frame-major: rotations[frame * joint_count + joint]
  std::vector<Vec3> root_positions;  // per frame, file units (cm for LaFAN1)

  void Resize(int frames, int joints);
  Quat& rotation(int frame, int joint) {
    return rotations[static_cast<size_t>(frame) * joint_count + joint];
  }
  const Quat& rotation(int frame, int joint) const {
    return rotations[static_cast<size_t>(frame) * joint_count + joint];
  }
};

// Global rotations and positions of every joint, for a run of frames.
struct GlobalClip {
  int joint_count = 0;
  int frame_count = 0;
  std::vector<Quat> rotations;  // frame-major, joint frame -> world
  std::vector<Vec3> positions;  // frame-major
  const Quat& rotation(int frame, int joint) const {
    return rotations[static_cast<size_t>(frame) * joint_count + joint];
  }
  const Vec3& position(int frame, int joint) const {
    return positions[static_cast<size_t>(frame) * joint_count + joint];
  }
};

// What the metrics' forward kinematics needs: parents and constant bone offsets (the root's
// entry is unused; its per-frame position comes from LocalClip::root_positions).
struct BenchmarkSkeleton {
  std::vector<int> parents;
  std::vector<Vec3> offsets;
  int joint_count() const { return static_cast<int>(parents.size()); }
};

// FK of frames [first, first + count) of `local`: global_rot[j] = global_rot[parent] *
// local_rot[j]; global_pos[j] = global_pos[parent] + global_rot[parent] * offset[j]; the root
// (joint 0) takes root_positions. Throws silk::Error if the joint counts differ.
GlobalClip ForwardKinematics(const BenchmarkSkeleton& skeleton, const LocalClip& local, int first,
                             int count);

// ForwardAxis, ParseForwardAxis, FormatForwardAxis: dataio/features.h.

// --- Selection --------------------------------------------------------------------------

// Every *.bvh directly in `folders` whose subject is in `subjects`, sorted by file name (then
// by full path). Throws silk::Error if a folder cannot be read.
std::vector<std::string> SelectBenchmarkFiles(const std::vector<std::string>& folders,
                                              const std::vector<int>& subjects);

// RMIB rule: windows [s, s + window) for s = 0, offset, ... while s + window < frames (strict).
int WindowCount(int frames, int window, int offset);
std::vector<int> WindowStarts(int frames, int window, int offset);

// --- Per-file and per-window data -------------------------------------------------------

// One BVH file in benchmark form: local quaternions of every frame (continuity pass over the
// whole file done), root positions, and the constant offsets (local translations of frame 0).
struct BenchmarkClip {
  std::string path;
  Skeleton skeleton;
  BenchmarkSkeleton fk_skeleton;
  LocalClip local;
};

// Requires exactly one root, at joint 0. Throws silk::Error naming `path`.
BenchmarkClip BenchmarkClipOfMotion(const Motion& motion, const std::string& path);
BenchmarkClip LoadBenchmarkClip(const std::string& path);

// In-place sign-continuity pass: for t = 1..T-1, per joint, q[t] <- -q[t] if dot(q[t-1],q[t])<0.
void MakeSignsContinuous(LocalClip* clip);

// Canonicalisation (spec 2.2): subtract the window-mean root X and Z from every frame, then
// turn about world Y (about the new origin) so that the root's forward axis at `facing_frame`,
// projected onto XZ, points along +X. Only the root's rotation and position change. A forward
// axis that is (nearly) vertical at the facing frame leaves the yaw unchanged.
void CanonicaliseWindow(LocalClip* window, const ForwardAxis& forward, int facing_frame);

// The yaw (rotation about +Y) that maps +X onto the horizontal part of `root_rotation *
// forward`; identity when that part is shorter than 1e-6.
Quat FacingYaw(const Quat& root_rotation, const ForwardAxis& forward);
// Whether that facing is well defined: the horizontal part at least kFacingDefinedHorizontal
// (dataio/features.h) of the forward axis's length.
bool FacingDefined(const Quat& root_rotation, const ForwardAxis& forward);

struct BenchmarkWindow {
  std::string file;  // the source file's name (no folder)
  int start = 0;     // first frame in the file
  LocalClip local;   // canonicalised ground truth of the whole window
};

BenchmarkWindow CutWindow(const BenchmarkClip& clip, int start, int length,
                          const ForwardAxis& forward, int facing_frame);

// --- Statistics (spec 2.4) ---------------------------------------------------------------

struct BenchmarkStats {
  BenchmarkSkeleton skeleton;         // offsets from frame 0 of the first train window
  std::vector<double> position_mean;  // 3J, index 3 * joint + axis
  std::vector<double> position_std;   // 3J, population std (ddof 0)
  int window_count = 0;
  long long frame_count = 0;  // windows x window length
};

// Running sums of the statistics, one clip at a time (so clips need not stay in memory).
class BenchmarkStatsAccumulator {
 public:
  BenchmarkStatsAccumulator(int window, int offset, const ForwardAxis& forward, int facing_frame);
  void Add(const BenchmarkClip& clip);  // every window of the clip
  // Throws silk::Error if there was no window or a coordinate never varies.
  BenchmarkStats Finish() const;

 private:
  int window_, offset_, facing_frame_;
  ForwardAxis forward_;
  BenchmarkStats stats_;
  Skeleton first_skeleton_;  // the joint tree every clip must have (that of the first window's)
  std::string first_path_;
  std::vector<double> sum_, sum_sq_;
};

// Mean/std of global positions over every frame of every window (canonicalised like the test
// windows). Throws silk::Error if there is no window, the skeletons differ, or a std is 0.
BenchmarkStats ComputeBenchmarkStats(const std::vector<const BenchmarkClip*>& clips, int window,
                                     int offset, const ForwardAxis& forward, int facing_frame);

// --- The whole benchmark ------------------------------------------------------------------

struct BenchmarkOptions {
  std::vector<std::string> folders;
  std::vector<int> train_subjects{1, 2, 3, 4};
  std::vector<int> test_subjects{5};
  int test_window = 65;
  int test_offset = 40;
  int stats_window = 50;
  int stats_offset = 20;
  int context = kContextFrames;  // frames 0..context-1 are given; facing at frame context-1
  ForwardAxis forward;
  // Instead of `forward`, use DetectFeatureRig (dataio/features.h) on the first training file;
  // an error if the detected pelvis is not the root joint.
  bool detect_forward = false;
  std::function<void(const std::string&)> progress;  // optional, one line per file
};

struct Benchmark {
  std::vector<std::string> train_files;
  std::vector<std::string> test_files;
  BenchmarkStats stats;
  std::vector<BenchmarkWindow> windows;  // test windows, files sorted by name, then by start
  int context = kContextFrames;
  ForwardAxis forward;    // the one used (detected or given)
  std::vector<int> feet;  // foot joints of the test skeleton (FindFootJoints), for foot skate
};

// Loads each selected file once. Throws silk::Error if no train or no test file is found, if
// the two subject sets overlap, or if the skeletons differ.
Benchmark LoadBenchmark(const BenchmarkOptions& options);

}  // namespace silk
