#include "dataio/skeleton.h"

#include <cfloat>
#include <cmath>
#include <unordered_set>

#include "lib/util/error.h"

namespace silk {

namespace {

// Offsets are compared to the BVH writer's precision (6 decimals), so a skeleton that was
// written and read back compares equal to the original.
constexpr double kOffsetTolerance = 1e-6;

bool NearlyEqual(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return (a - b).cwiseAbs().maxCoeff() <= kOffsetTolerance;
}

bool IsNameSpace(char c) {
  return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f' || c == '\n';
}

}  // namespace

bool FitsFloat32(double value) { return std::isfinite(value) && std::fabs(value) <= FLT_MAX; }

const char* JointNameProblem(const std::string& name) {
  if (name.empty()) return "is empty";
  if (name.find('\n') != std::string::npos) return "contains a newline";
  if (IsNameSpace(name.front()) || IsNameSpace(name.back())) {
    return "starts or ends with whitespace";
  }
  if (name.back() == '{') return "ends in '{'";
  return nullptr;
}

void ValidateSkeleton(const Skeleton& skeleton, const std::string& where) {
  if (skeleton.joints.empty()) throw Error(where + ": the skeleton has no joints");
  std::vector<int> depth(skeleton.joints.size(), 0);
  std::unordered_set<std::string> names;
  for (int j = 0; j < skeleton.joint_count(); ++j) {
    const Joint& joint = skeleton.joints[j];
    const std::string at =
        where + ": joint " + std::to_string(j) + " '" + Printable(joint.name) + "'";
    if (const char* problem = JointNameProblem(joint.name))
      throw Error(at + ": the name " + problem);
    if (!names.insert(joint.name).second) throw Error(at + ": the name is used twice");
    if (joint.parent < -1 || joint.parent >= j) {
      throw Error(at + " has parent " + std::to_string(joint.parent) +
                  ", not -1 or an earlier joint");
    }
    depth[j] = joint.parent < 0 ? 0 : depth[joint.parent] + 1;
    if (depth[j] > kMaxSkeletonDepth) {
      throw Error(at + ": the hierarchy is deeper than " + std::to_string(kMaxSkeletonDepth) +
                  " joints");
    }
    if (joint.channels.size() > static_cast<size_t>(kMaxChannelsPerJoint)) {
      throw Error(at + " has " + std::to_string(joint.channels.size()) + " channels (at most 6)");
    }
    for (size_t c = 0; c < joint.channels.size(); ++c) {
      const Channel& channel = joint.channels[c];
      if (channel.axis < 0 || channel.axis > 2) {
        throw Error(at + " has a channel with axis " + std::to_string(channel.axis));
      }
      for (size_t k = 0; k < c; ++k) {
        if (joint.channels[k].is_rotation == channel.is_rotation &&
            joint.channels[k].axis == channel.axis) {
          throw Error(at + " lists a channel twice");
        }
      }
    }
    for (const Eigen::Vector3d* offset :
         {&joint.offset, joint.end_site ? &*joint.end_site : nullptr}) {
      if (offset == nullptr) continue;
      for (int k = 0; k < 3; ++k) {
        if (!FitsFloat32((*offset)[k])) {
          throw Error(at + " has an offset that is not finite or beyond float32");
        }
      }
    }
  }
  if (skeleton.channel_count() == 0) throw Error(where + ": the skeleton has no channels");
}

void CheckUtf8Names(const Skeleton& skeleton, const std::string& where) {
  for (int j = 0; j < skeleton.joint_count(); ++j) {
    if (!IsValidUtf8(skeleton.joints[j].name)) {
      throw Error(where + ": joint " + std::to_string(j) + " name '" +
                  Printable(skeleton.joints[j].name) +
                  "' is not valid UTF-8 (feature streams and model files store names as UTF-8)");
    }
  }
}

const char* ChannelName(const Channel& channel) {
  static const char* const kRotation[3] = {"Xrotation", "Yrotation", "Zrotation"};
  static const char* const kPosition[3] = {"Xposition", "Yposition", "Zposition"};
  return channel.is_rotation ? kRotation[channel.axis] : kPosition[channel.axis];
}

int Skeleton::channel_count() const {
  int count = 0;
  for (const Joint& joint : joints) count += static_cast<int>(joint.channels.size());
  return count;
}

std::vector<int> Skeleton::channel_offsets() const {
  std::vector<int> offsets;
  offsets.reserve(joints.size());
  int next = 0;
  for (const Joint& joint : joints) {
    offsets.push_back(next);
    next += static_cast<int>(joint.channels.size());
  }
  return offsets;
}

int Skeleton::find(const std::string& name) const {
  for (int j = 0; j < joint_count(); ++j) {
    if (joints[j].name == name) return j;
  }
  return -1;
}

std::vector<int> Skeleton::children(int joint) const {
  std::vector<int> result;
  for (int j = 0; j < joint_count(); ++j) {
    if (joints[j].parent == joint) result.push_back(j);
  }
  return result;
}

std::vector<int> Skeleton::rotation_order(int joint) const {
  std::vector<int> order;
  for (const Channel& channel : joints[joint].channels) {
    if (channel.is_rotation) order.push_back(channel.axis);
  }
  return order;
}

bool Skeleton::operator==(const Skeleton& other) const {
  if (joints.size() != other.joints.size()) return false;
  for (size_t j = 0; j < joints.size(); ++j) {
    const Joint& a = joints[j];
    const Joint& b = other.joints[j];
    if (a.name != b.name || a.parent != b.parent || !NearlyEqual(a.offset, b.offset)) return false;
    if (a.channels.size() != b.channels.size()) return false;
    for (size_t c = 0; c < a.channels.size(); ++c) {
      if (a.channels[c].is_rotation != b.channels[c].is_rotation ||
          a.channels[c].axis != b.channels[c].axis) {
        return false;
      }
    }
    if (a.end_site.has_value() != b.end_site.has_value()) return false;
    if (a.end_site && !NearlyEqual(*a.end_site, *b.end_site)) return false;
  }
  return true;
}

std::string JointTreeDifference(const Skeleton& a, const Skeleton& b) {
  if (a.joint_count() != b.joint_count()) {
    return std::to_string(b.joint_count()) + (b.joint_count() == 1 ? " joint" : " joints") +
           " instead of " + std::to_string(a.joint_count());
  }
  for (int j = 0; j < a.joint_count(); ++j) {
    if (a.joints[j].name != b.joints[j].name) {
      return "joint " + std::to_string(j) + " is '" + b.joints[j].name + "' instead of '" +
             a.joints[j].name + "'";
    }
    if (a.joints[j].parent != b.joints[j].parent) {
      return "joint " + std::to_string(j) + " '" + a.joints[j].name + "' has parent " +
             std::to_string(b.joints[j].parent) + " instead of " +
             std::to_string(a.joints[j].parent);
    }
  }
  return "";
}

bool SameJointTree(const Skeleton& a, const Skeleton& b) { return JointTreeDifference(a, b).empty(); }

std::string SkeletonMismatch(const std::string& what, const Skeleton& skeleton,
                             const std::string& other, const Skeleton& expected) {
  const std::string difference = JointTreeDifference(expected, skeleton);
  if (difference.empty()) return "";
  return what + ": another skeleton than " + other + ": " + difference;
}

}  // namespace silk
