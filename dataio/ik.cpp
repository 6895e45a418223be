#include "dataio/ik.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <sstream>

#include "lib/util/error.h"
#include "lib/util/text.h"

namespace silk {

namespace {

std::string Canonical(const std::string& name) {
  std::string out;
  size_t colon = name.rfind(':');
  for (char c : colon == std::string::npos ? name : name.substr(colon + 1)) {
    out += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  }
  return out;
}

int FindCanonical(const Skeleton& skeleton, const std::string& canonical_name) {
  for (int j = 0; j < skeleton.joint_count(); ++j) {
    if (Canonical(skeleton.joints[j].name) == canonical_name) return j;
  }
  return -1;
}

bool IsChain(const Skeleton& skeleton, const IkChain& c) {
  return c.root >= 0 && c.mid >= 0 && c.end >= 0 && skeleton.joints[c.mid].parent == c.root &&
         skeleton.joints[c.end].parent == c.mid;
}

// Candidate chains per limb, one per naming convention (canonical names).
using LimbNames = std::vector<std::array<const char*, 3>>;

const std::vector<LimbNames>& LegConventions() {
  static const std::vector<LimbNames> legs = {{{"leftupleg", "leftleg", "leftfoot"},
                                               {"upperleg_l", "lowerleg_l", "foot_l"},
                                               {"lfemur", "ltibia", "lfoot"},
                                               {"leftthigh", "leftshin", "leftfoot"},
                                               {"thigh_l", "calf_l", "foot_l"}},
                                              {{"rightupleg", "rightleg", "rightfoot"},
                                               {"upperleg_r", "lowerleg_r", "foot_r"},
                                               {"rfemur", "rtibia", "rfoot"},
                                               {"rightthigh", "rightshin", "rightfoot"},
                                               {"thigh_r", "calf_r", "foot_r"}}};
  return legs;
}

const std::vector<LimbNames>& ArmConventions() {
  static const std::vector<LimbNames> arms = {{{"leftarm", "leftforearm", "lefthand"},
                                               {"upperarm_l", "lowerarm_l", "hand_l"},
                                               {"lhumerus", "lradius", "lwrist"}},
                                              {{"rightarm", "rightforearm", "righthand"},
                                               {"upperarm_r", "lowerarm_r", "hand_r"},
                                               {"rhumerus", "rradius", "rwrist"}}};
  return arms;
}

void AddLimbs(const Skeleton& skeleton, const std::vector<LimbNames>& limbs,
              std::vector<IkChain>* chains) {
  for (const LimbNames& conventions : limbs) {
    for (const auto& names : conventions) {
      IkChain c{FindCanonical(skeleton, names[0]), FindCanonical(skeleton, names[1]),
                FindCanonical(skeleton, names[2])};
      if (IsChain(skeleton, c)) {
        chains->push_back(c);
        break;
      }
    }
  }
}

bool InSubtree(const Skeleton& skeleton, int joint, int ancestor) {
  for (int j = joint; j >= 0; j = skeleton.joints[j].parent) {
    if (j == ancestor) return true;
  }
  return false;
}

Vec3 AnyPerpendicular(const Vec3& u) {
  Vec3 axis = std::abs(u.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY();
  return u.cross(axis).normalized();
}

// Distance from the mid joint to the line root -> end of a triangle with sides l1 (root-mid),
// l2 (mid-end) and d (root-end, within [|l1 - l2|, l1 + l2]): Heron's formula with the
// factors as differences of the sides, which stays accurate at a straight or folded limb,
// where l1^2 - along^2 (or the arccosine of the law of cosines) cancels.
double TriangleHeight(double l1, double l2, double d) {
  const double product = (l1 + l2 - d) * (d + l1 - l2) * (d - l1 + l2) * (l1 + l2 + d);
  return std::sqrt(std::max(0.0, product)) / (2.0 * d);
}

// How far the solved root -> end distance stays from the target's, given `difference` =
// current minus target distance: all of it while within `tolerance` (the knee angle is kept),
// blending linearly to 0 at 2 x `tolerance` (the target distance is met).
double DistanceSlack(double difference, double tolerance) {
  const double size = std::abs(difference);
  if (size <= tolerance) return difference;
  if (size >= 2.0 * tolerance) return 0.0;
  return std::copysign(2.0 * tolerance - size, difference);
}

bool HasAllPositionChannels(const Joint& joint) {
  bool axes[3] = {false, false, false};
  for (const Channel& c : joint.channels) {
    if (!c.is_rotation) axes[c.axis] = true;
  }
  return axes[0] && axes[1] && axes[2];
}

// Smallest rotation taking direction `from` onto direction `to`.
Mat3 RotationBetween(const Vec3& from, const Vec3& to) {
  return Quat::FromTwoVectors(from, to).toRotationMatrix();
}

}  // namespace

IkMode ParseIkMode(const std::string& text) {
  if (text == "none") return IkMode::kNone;
  if (text == "legs") return IkMode::kLegs;
  if (text == "limbs") return IkMode::kLimbs;
  throw Error("--ik must be none, legs or limbs, not '" + text + "'");
}

std::vector<IkChain> FindIkChains(const Skeleton& skeleton, IkMode mode) {
  std::vector<IkChain> chains;
  if (mode == IkMode::kNone) return chains;
  AddLimbs(skeleton, LegConventions(), &chains);
  if (mode == IkMode::kLimbs) AddLimbs(skeleton, ArmConventions(), &chains);
  return chains;
}

std::vector<IkChain> ParseIkChains(const Skeleton& skeleton, const std::string& text) {
  std::vector<IkChain> chains;
  std::stringstream all(text);
  std::string chain_text;
  while (std::getline(all, chain_text, ';')) {
    if (Trim(chain_text).empty()) continue;
    std::stringstream parts(chain_text);
    std::string name;
    std::vector<int> joints;
    while (std::getline(parts, name, ',')) {
      name = Trim(name);
      int j = skeleton.find(name);
      if (j < 0) throw Error("IK chain '" + Trim(chain_text) + "': no joint named '" + name + "'");
      joints.push_back(j);
    }
    if (joints.size() != 3) {
      throw Error("IK chain '" + Trim(chain_text) + "' must name three joints A,B,C");
    }
    IkChain c{joints[0], joints[1], joints[2]};
    if (!IsChain(skeleton, c)) {
      throw Error("IK chain '" + Trim(chain_text) +
                  "': joints must be parent -> child -> grandchild");
    }
    chains.push_back(c);
  }
  if (chains.empty()) throw Error("--ik-chains names no chain (expected \"A,B,C;D,E,F\")");
  return chains;
}

void SolveTwoBoneIk(const Skeleton& skeleton, const IkChain& chain, const Vec3& target,
                    const Vec3& pole, GlobalPose& pose, double tolerance) {
  const int joints = skeleton.joint_count();
  const Vec3 a = pose.position[chain.root];
  const Vec3 b = pose.position[chain.mid];
  const Vec3 c = pose.position[chain.end];
  if ((c - target).norm() <= tolerance) return;  // already met: the limb stays as FK gives it
  const double l1 = (b - a).norm();
  const double l2 = (c - b).norm();
  if (l1 <= 0.0 || l2 <= 0.0) return;  // a zero-length bone cannot bend

  // Every other joint under the chain's root keeps its transform relative to its parent.
  std::vector<Mat3> relative_rotation(joints);
  std::vector<Vec3> relative_translation(joints);
  for (int j = chain.root + 1; j < joints; ++j) {
    int p = skeleton.joints[j].parent;
    if (p < 0 || !InSubtree(skeleton, j, chain.root)) continue;
    relative_rotation[j] = pose.rotation[p].transpose() * pose.rotation[j];
    relative_translation[j] = pose.rotation[p].transpose() * (pose.position[j] - pose.position[p]);
  }

  Vec3 to_target = target - a;
  double distance = to_target.norm();
  Vec3 u = distance > 1e-12 ? Vec3(to_target / distance) : Vec3((c - a).normalized());
  const double reach = std::clamp(distance + DistanceSlack((c - a).norm() - distance, tolerance),
                                  std::abs(l1 - l2), l1 + l2);
  if (reach <= 1e-12) return;  // equal bones folded onto the root: any bend is a solution
  const double along = (l1 * l1 - l2 * l2 + reach * reach) / (2.0 * reach);
  const double across = TriangleHeight(l1, l2, reach);
  // The bend plane: the pole's, unless the pole is on the root-target line (within the
  // tolerance, where its side is noise), then the current mid joint's, then any.
  const double on_line = std::max(1e-9 * l1, tolerance);
  Vec3 bend = (pole - a) - (pole - a).dot(u) * u;
  if (bend.norm() <= on_line) bend = (b - a) - (b - a).dot(u) * u;
  Vec3 v = bend.norm() <= on_line ? AnyPerpendicular(u) : Vec3(bend.normalized());

  const Vec3 new_b = a + along * u + across * v;
  const Vec3 new_c = a + reach * u;
  const Mat3 turn_root = RotationBetween(b - a, new_b - a);
  const Mat3 turn_mid = RotationBetween(turn_root * (c - b), new_c - new_b);
  pose.rotation[chain.root] = turn_root * pose.rotation[chain.root];
  pose.rotation[chain.mid] = turn_mid * turn_root * pose.rotation[chain.mid];
  pose.position[chain.mid] = new_b;
  pose.position[chain.end] = new_c;

  for (int j = chain.root + 1; j < joints; ++j) {
    if (j == chain.mid || j == chain.end) continue;
    int p = skeleton.joints[j].parent;
    if (p < 0 || !InSubtree(skeleton, j, chain.root)) continue;
    pose.rotation[j] = pose.rotation[p] * relative_rotation[j];
    pose.position[j] = pose.position[p] + pose.rotation[p] * relative_translation[j];
  }
}

double IkTolerance(const Skeleton& skeleton, const IkChain& chain, const GlobalPose& pose,
                   const double* root_space_positions, double precision) {
  // The path from the skeleton's root down to the end joint.
  std::vector<int> path;
  for (int j = chain.end; j >= 0; j = skeleton.joints[j].parent) path.insert(path.begin(), j);
  // The anchor: the deepest joint of the path that, like all its ancestors, has the three
  // position channels (ConsistentGlobalPose gives it its predicted position); else the root.
  size_t anchor = 0;
  while (HasAllPositionChannels(skeleton.joints[path[anchor]]) && anchor + 1 < path.size() &&
         HasAllPositionChannels(skeleton.joints[path[anchor + 1]])) {
    ++anchor;
  }
  auto stored = [&](int j) {
    return Vec3(root_space_positions[3 * j], root_space_positions[3 * j + 1],
                root_space_positions[3 * j + 2])
        .norm();
  };
  double scale = stored(path[anchor]) + stored(chain.end);
  for (size_t k = anchor + 1; k < path.size(); ++k) {
    scale += (pose.position[path[k]] - pose.position[path[k - 1]]).norm();
  }
  return kIkToleranceUlps * precision * scale;
}

}  // namespace silk
