#include "dataio/mirror.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "lib/util/error.h"

namespace silk {

namespace {

std::string FormatOffset(const Vec3& v) {
  char text[96];
  // To 0.001 file units, without "-0".
  auto round = [](double x) { return std::round(x * 1000.0) / 1000.0 + 0.0; };
  std::snprintf(text, sizeof(text), "(%g, %g, %g)", round(v.x()), round(v.y()), round(v.z()));
  return text;
}

std::string Quoted(const Skeleton& skeleton, int joint) {
  return "'" + skeleton.joints[joint].name + "'";
}

}  // namespace

std::vector<std::string> MirrorNameCandidates(const std::string& name) {
  std::vector<std::string> out;
  // "Left"/"Right" anywhere, in the case the name uses.
  for (auto [from, to] : {std::pair<const char*, const char*>{"Left", "Right"},
                          {"Right", "Left"},
                          {"left", "right"},
                          {"right", "left"},
                          {"LEFT", "RIGHT"},
                          {"RIGHT", "LEFT"}}) {
    const size_t at = name.find(from);
    if (at != std::string::npos)
      out.push_back(name.substr(0, at) + to + name.substr(at + std::string(from).size()));
  }
  const size_t n = name.size();
  // Suffixes: "_L", ".L", "_l", ".l" (and R).
  if (n >= 3 && (name[n - 2] == '_' || name[n - 2] == '.')) {
    const char c = name[n - 1];
    const char other = c == 'L' ? 'R' : c == 'R' ? 'L' : c == 'l' ? 'r' : c == 'r' ? 'l' : 0;
    if (other) out.push_back(name.substr(0, n - 1) + other);
  }
  // Prefixes: "L_", "l_", then a lone "L"/"l" before the rest ("LHipJoint", "lfemur").
  if (n >= 2) {
    const char c = name[0];
    const char other = c == 'L' ? 'R' : c == 'R' ? 'L' : c == 'l' ? 'r' : c == 'r' ? 'l' : 0;
    if (other) out.push_back(std::string(1, other) + name.substr(1));
  }
  return out;
}

MirrorMap MirrorMapOf(const Skeleton& skeleton, const FeatureRig& rig) {
  const int joints = skeleton.joint_count();
  MirrorMap map;
  map.partner.resize(joints);
  for (int j = 0; j < joints; ++j) {
    map.partner[j] = j;
    for (const std::string& candidate : MirrorNameCandidates(skeleton.joints[j].name)) {
      const int found = skeleton.find(candidate);
      if (found >= 0 && found != j) {
        map.partner[j] = found;
        break;
      }
    }
  }
  const std::string what = "the skeleton is not left/right symmetric: ";
  for (int j = 0; j < joints; ++j) {
    const int p = map.partner[j];
    if (map.partner[p] != j)
      throw Error(what + "joint " + Quoted(skeleton, j) + " pairs with " + Quoted(skeleton, p) +
                  " by name, but " + Quoted(skeleton, p) + " with " +
                  Quoted(skeleton, map.partner[p]));
    const int parent = skeleton.joints[j].parent, partner_parent = skeleton.joints[p].parent;
    if ((parent < 0) != (partner_parent < 0) ||
        (parent >= 0 && map.partner[parent] != partner_parent))
      throw Error(what + "the parents of " + Quoted(skeleton, j) + " and its partner " +
                  Quoted(skeleton, p) + " are not partners");
  }
  if (rig.pelvis < 0 || rig.pelvis >= joints)
    throw Error("mirroring: pelvis index " + std::to_string(rig.pelvis) + " is not a joint");
  if (map.partner[rig.pelvis] != rig.pelvis)
    throw Error(what + "the pelvis " + Quoted(skeleton, rig.pelvis) + " has a partner " +
                Quoted(skeleton, map.partner[rig.pelvis]));
  // The rest pose's left-right axis: where the sides branch off the centre (the hips and the
  // shoulders of a biped), the offsets of the left joints minus their partners'.
  Vec3 axis = Vec3::Zero();
  for (int j = 0; j < joints; ++j) {
    const int parent = skeleton.joints[j].parent;
    if (parent < 0 || map.partner[j] == j || map.partner[parent] != parent) continue;
    const Vec3 d = skeleton.joints[j].offset - skeleton.joints[map.partner[j]].offset;
    // Count each pair once, oriented like the first pair.
    if (j < map.partner[j]) axis += axis.dot(d) < 0 ? -d : d;
  }
  if (axis.norm() < 1e-9)
    throw Error(what +
                "no left and right joints branch off the centre at different rest offsets, "
                "so there is no mirror plane");
  axis.normalize();
  // A coordinate axis exactly when it is one to rounding: the reflection is then exact.
  for (int k = 0; k < 3; ++k)
    if (std::abs(std::abs(axis[k]) - 1.0) < 1e-9) axis = Vec3::Unit(k);
  map.rest_reflection = Mat3::Identity() - 2.0 * axis * axis.transpose();
  // The pelvis and the joints above it place the body in the world (a root's offset is its
  // start position): their offsets need not be symmetric.
  std::vector<bool> placement(joints, false);
  for (int j = rig.pelvis; j >= 0; j = skeleton.joints[j].parent) placement[j] = true;
  for (int j = 0; j < joints; ++j) {
    if (placement[j]) continue;
    const Vec3 mirrored = map.rest_reflection * skeleton.joints[j].offset;
    const Vec3& partner = skeleton.joints[map.partner[j]].offset;
    const double tolerance = std::max(0.01, 0.01 * skeleton.joints[j].offset.norm());
    if ((mirrored - partner).norm() <= tolerance) continue;
    if (map.partner[j] == j)
      throw Error(what + "the rest offset of " + Quoted(skeleton, j) + " " + FormatOffset(partner) +
                  " is not on the mirror plane (its mirror image is " + FormatOffset(mirrored) +
                  "; mirroring needs a rig whose rest pose is symmetric, as LaFAN1's)");
    throw Error(what + "the rest offset of " + Quoted(skeleton, map.partner[j]) + " " +
                FormatOffset(partner) + " is not the mirror image " + FormatOffset(mirrored) +
                " of that of " + Quoted(skeleton, j) +
                " (mirroring needs a rig whose rest pose is symmetric, as LaFAN1's)");
  }
  return map;
}

void MirrorPose(const MirrorMap& map, const FeatureRig& rig, const double* pose, double* out) {
  const int joints = static_cast<int>(map.partner.size());
  const GlobalPose global = GlobalPoseOfFeatures(pose, joints);
  const Mat3 world = Vec3(1.0, 1.0, -1.0).asDiagonal();
  GlobalPose mirrored;
  mirrored.rotation.resize(joints);
  mirrored.position.resize(joints);
  for (int j = 0; j < joints; ++j) {
    const int p = map.partner[j];
    mirrored.position[p] = world * global.position[j];
    mirrored.rotation[p] = world * global.rotation[j] * map.rest_reflection;
  }
  PoseOfGlobal(mirrored, rig, out);
}

MirrorMode ParseMirrorMode(const std::string& text, const std::string& option) {
  if (text == "auto") return MirrorMode::kAuto;
  if (text == "on") return MirrorMode::kOn;
  if (text == "off") return MirrorMode::kOff;
  throw Error(option + " '" + text + "': expected auto, on or off");
}

std::optional<MirrorMap> MirrorMapFor(MirrorMode mode, const Skeleton& skeleton,
                                      const FeatureRig& rig, const std::string& option,
                                      std::string* why_not) {
  if (mode == MirrorMode::kOff) return std::nullopt;
  try {
    return MirrorMapOf(skeleton, rig);
  } catch (const Error& e) {
    if (mode == MirrorMode::kOn) throw Error(option + ": " + e.what());
    if (why_not) *why_not = e.what();
    return std::nullopt;
  }
}

}  // namespace silk
