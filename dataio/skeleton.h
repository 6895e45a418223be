#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

namespace silk {

// One BVH channel: a translation or a rotation about one axis (0 = X, 1 = Y, 2 = Z).
struct Channel {
  bool is_rotation = false;
  int axis = 0;
};

// The channel's BVH name: "Xposition" ... "Zrotation" (what the writers write).
const char* ChannelName(const Channel& channel);

struct Joint {
  std::string name;
  int parent = -1;  // index of the parent joint, -1 for a root; always < this joint's index
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  std::vector<Channel> channels;            // in file order
  std::optional<Eigen::Vector3d> end_site;  // OFFSET of the joint's End Site, if it has one
};

// What every silk reader and writer accepts (the BVH reader's rules, docs/conventions.md).
constexpr int kMaxSkeletonDepth = 512;  // levels below a ROOT
constexpr int kMaxChannelsPerJoint = 6;

// The hierarchy of a BVH file. Joints are in file (depth-first) order, so a parent always
// comes before its children. A file may have several ROOTs (rare); each has parent -1.
struct Skeleton {
  std::vector<Joint> joints;

  int joint_count() const { return static_cast<int>(joints.size()); }
  int channel_count() const;                 // total channels of a motion line
  std::vector<int> channel_offsets() const;  // first channel of each joint in a motion line
  int find(const std::string& name) const;   // joint index by exact name, -1 if none
  std::vector<int> children(int joint) const;
  // The rotation order of a joint as axis indices in channel (file) order; e.g. "Zrotation
  // Yrotation Xrotation" gives {2, 1, 0}. Empty if the joint has no rotation channels.
  std::vector<int> rotation_order(int joint) const;
  bool operator==(const Skeleton& other) const;  // same hierarchy, channels and offsets
};

// Whether two skeletons have the same joints by name, in the same order, with the same parents
// (what a model compares: offsets and channels may differ); JointTreeDifference: "" if so, else
// the first difference of `b` from `a` ("joint 3 is 'X' instead of 'Y'", ...).
bool SameJointTree(const Skeleton& a, const Skeleton& b);
std::string JointTreeDifference(const Skeleton& a, const Skeleton& b);
// The one-line message of every "another skeleton" error, "" when `skeleton` has the joint tree
// of `expected`: "<what>: another skeleton than <other>: <JointTreeDifference(expected,
// skeleton)>", e.g. "walk.bvh: another skeleton than the model's: joint 3 is 'Spine' instead of
// 'Spine1'".
std::string SkeletonMismatch(const std::string& what, const Skeleton& skeleton,
                             const std::string& other, const Skeleton& expected);

// A BVH clip: skeleton plus the raw channel values (degrees and file units), frame-major.
struct Motion {
  Skeleton skeleton;
  double frame_time = 1.0 / 30.0;
  int frame_count = 0;
  std::vector<double> values;  // frame_count * skeleton.channel_count()

  double* frame(int f) { return values.data() + static_cast<size_t>(f) * skeleton.channel_count(); }
  const double* frame(int f) const {
    return values.data() + static_cast<size_t>(f) * skeleton.channel_count();
  }
  double fps() const { return 1.0 / frame_time; }
};

// Throws silk::Error("WHERE: joint I 'NAME' ...", one line) unless `skeleton` is one the BVH
// reader would accept: at least one joint and one channel; each parent -1 or an earlier joint,
// at most kMaxSkeletonDepth levels deep; names non-empty, unique, without a newline, without
// leading or trailing whitespace and not ending in '{'; at most 6 channels per joint, none
// repeated, axes 0..2; offsets finite and within float32. The feature-stream reader and both
// writers call it, so that whatever silk writes, silk reads back.
void ValidateSkeleton(const Skeleton& skeleton, const std::string& where);
// Why the BVH reader could not read `name` back as the same joint name ("is empty", "contains
// a newline", "starts or ends with whitespace", "ends in '{'"), or nullptr: the one rule for
// joint names, applied by ValidateSkeleton and by the BVH reader to the names it reads.
const char* JointNameProblem(const std::string& name);
// Throws silk::Error("WHERE: joint I name '...' is not valid UTF-8 ...") for a name that a
// feature stream or model file (JSON) cannot store; the BVH reader itself accepts any bytes.
void CheckUtf8Names(const Skeleton& skeleton, const std::string& where);
// True for a finite value whose magnitude float32 can hold (feature streams, model files).
bool FitsFloat32(double value);

}  // namespace silk
