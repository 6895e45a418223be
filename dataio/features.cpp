#include "dataio/features.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <string>

#include "dataio/rotation.h"
#include "lib/util/error.h"
#include "lib/util/text.h"

namespace silk {

namespace {

std::string StripNamespace(const std::string& lower_name) {
  size_t colon = lower_name.rfind(':');
  return colon == std::string::npos ? lower_name : lower_name.substr(colon + 1);
}

// Index of the first joint whose name (case-insensitive, namespace prefix ignored) is one of
// `candidates`, trying candidates in order of preference; -1 if none.
int FindByNames(const Skeleton& skeleton, const std::vector<std::string>& candidates) {
  for (const std::string& candidate : candidates) {
    for (int j = 0; j < skeleton.joint_count(); ++j) {
      if (StripNamespace(Lower(skeleton.joints[j].name)) == candidate) return j;
    }
  }
  return -1;
}

// The way out of a failed detection, appended to its one-line error.
const char kRigHint[] =
    "; name the pelvis and the pelvis-local axis the character faces with silk bvh2feat "
    "--pelvis NAME --forward AXIS (AXIS one of +X -X +Y -Y +Z -Z; see docs/features.md)";

}  // namespace

int FindPelvisJoint(const Skeleton& skeleton) {
  int by_name = FindByNames(skeleton, {"hips", "pelvis", "hip", "bip01_pelvis", "bip01 pelvis"});
  if (by_name >= 0) return by_name;
  for (int j = 0; j < skeleton.joint_count(); ++j) {
    if (skeleton.children(j).size() >= 2) return j;
  }
  return -1;
}

namespace {

// Left/right joints whose difference spans the character's left-right axis, by the naming
// conventions of LaFAN1, Bandai Namco, Mixamo and CMU (upper legs first, then shoulders).
bool FindLeftRight(const Skeleton& skeleton, int* left, int* right) {
  const std::vector<std::vector<std::string>> left_sets = {
      {"leftupleg", "upperleg_l", "lfemur", "leftthigh", "thigh_l", "l_thigh", "lefthip", "l_hip",
       "hip_l", "lhipjoint"},
      {"leftarm", "upperarm_l", "lhumerus", "leftshoulder", "shoulder_l", "lclavicle"}};
  const std::vector<std::vector<std::string>> right_sets = {
      {"rightupleg", "upperleg_r", "rfemur", "rightthigh", "thigh_r", "r_thigh", "righthip",
       "r_hip", "hip_r", "rhipjoint"},
      {"rightarm", "upperarm_r", "rhumerus", "rightshoulder", "shoulder_r", "rclavicle"}};
  for (size_t s = 0; s < left_sets.size(); ++s) {
    // Match left and right by the same convention (same candidate position).
    for (size_t c = 0; c < left_sets[s].size(); ++c) {
      int l = FindByNames(skeleton, {left_sets[s][c]});
      int r = FindByNames(skeleton, {right_sets[s][c]});
      if (l >= 0 && r >= 0) {
        *left = l;
        *right = r;
        return true;
      }
    }
  }
  return false;
}

// Yaw θ of a world rotation's forward axis: R_y(θ) maps +X onto the ground projection.
double YawOf(const Mat3& pelvis_rotation, const FeatureRig& rig) {
  Vec3 forward = pelvis_rotation.col(rig.forward.axis) * static_cast<double>(rig.forward.sign);
  return std::atan2(-forward.z(), forward.x());
}

Mat3 YawRotation(double cos_theta, double sin_theta) {
  Mat3 r;
  r << cos_theta, 0.0, sin_theta, 0.0, 1.0, 0.0, -sin_theta, 0.0, cos_theta;
  return r;
}

}  // namespace

FeatureRig DetectFeatureRig(const Motion& motion) {
  const int pelvis = FindPelvisJoint(motion.skeleton);
  if (pelvis < 0) {
    throw Error(std::string("feature rig: no pelvis joint (no joint named Hips, Pelvis, Hip or "
                            "Bip01_Pelvis, no joint with two children)") +
                kRigHint);
  }
  return DetectFeatureRig(motion, pelvis);
}

FeatureRig DetectFeatureRig(const Motion& motion, int pelvis) {
  const Skeleton& skeleton = motion.skeleton;
  if (pelvis < 0 || pelvis >= skeleton.joint_count()) {
    throw Error("feature rig: pelvis index " + std::to_string(pelvis) + " is not a joint");
  }
  FeatureRig rig;
  rig.pelvis = pelvis;
  int left = -1;
  int right = -1;
  if (!FindLeftRight(skeleton, &left, &right)) {
    throw Error(std::string("feature rig: cannot find left and right hips or shoulders by name "
                            "(LeftUpLeg/RightUpLeg, UpperLeg_L/UpperLeg_R, lfemur/rfemur, "
                            "LeftArm/RightArm, ...) to decide the forward axis") +
                kRigHint);
  }
  if (motion.frame_count <= 0) throw Error("feature rig: the motion has no frames");
  // Only upright frames vote (head within 26 degrees of vertical above the pelvis), so that
  // clips spent lying, sitting or crawling still decide by their standing frames; without
  // any upright frame (or a head), every frame votes.
  const int head = FindByNames(skeleton, {"head", "neck"});
  const Vec3 up(0.0, 1.0, 0.0);
  Vec3 weighted_sum = Vec3::Zero();
  Vec3 sum = Vec3::Zero();
  double total_weight = 0.0;
  int used = 0;
  for (int f = 0; f < motion.frame_count; ++f) {
    GlobalPose global = GlobalPoseOf(motion, f);
    Vec3 forward = (global.position[left] - global.position[right]).cross(up);
    double norm = forward.norm();
    if (norm < 1e-9) continue;
    Vec3 local = global.rotation[rig.pelvis].transpose() * (forward / norm);
    double weight = 1.0;
    if (head >= 0) {
      Vec3 spine = global.position[head] - global.position[rig.pelvis];
      weight = spine.norm() > 1e-9 && spine.normalized().dot(up) > 0.9 ? 1.0 : 0.0;
    }
    weighted_sum += weight * local;
    total_weight += weight;
    sum += local;
    ++used;
  }
  if (used == 0) {
    throw Error(std::string("feature rig: left and right hips coincide in every frame") + kRigHint);
  }
  Vec3 mean = total_weight > 0.0 ? Vec3(weighted_sum / total_weight) : Vec3(sum / used);
  Eigen::Index axis = 0;
  mean.cwiseAbs().maxCoeff(&axis);
  if (std::abs(mean[axis]) < 0.5) {
    throw Error("feature rig: no pelvis axis is consistently forward (best |mean cos| " +
                std::to_string(std::abs(mean[axis])) + " < 0.5)" + kRigHint);
  }
  rig.forward.axis = static_cast<int>(axis);
  rig.forward.sign = mean[axis] > 0 ? 1 : -1;
  return rig;
}

void PoseOfGlobal(const GlobalPose& global, const FeatureRig& rig, double* pose_out) {
  const int joints = static_cast<int>(global.position.size());
  const Vec3& pelvis = global.position[rig.pelvis];
  const double theta = YawOf(global.rotation[rig.pelvis], rig);
  const double c = std::cos(theta);
  const double s = std::sin(theta);
  const Mat3 inverse_yaw = YawRotation(c, s).transpose();
  const Vec3 origin(pelvis.x(), 0.0, pelvis.z());
  pose_out[0] = pelvis.x();
  pose_out[1] = pelvis.z();
  pose_out[2] = c;
  pose_out[3] = s;
  double* positions = pose_out + PosePositionOffset();
  double* rotations = pose_out + PoseRotationOffset(joints);
  for (int j = 0; j < joints; ++j) {
    Vec3 p = inverse_yaw * (global.position[j] - origin);
    Vec6 six = MatrixTo6D(inverse_yaw * global.rotation[j]);
    for (int k = 0; k < 3; ++k) positions[3 * j + k] = p[k];
    for (int k = 0; k < 6; ++k) rotations[6 * j + k] = six[k];
  }
}

PoseMatrix PosesOf(const Motion& motion, const FeatureRig& rig) {
  const int joints = motion.skeleton.joint_count();
  if (rig.pelvis < 0 || rig.pelvis >= joints) throw Error("features: pelvis index out of range");
  PoseMatrix poses(motion.frame_count, PoseSize(joints));
  for (int f = 0; f < motion.frame_count; ++f) {
    PoseOfGlobal(GlobalPoseOf(motion, f), rig, poses.row(f).data());
  }
  return poses;
}

GlobalPose GlobalPoseOfFeatures(const double* pose, int joints) {
  const GroundFrame t = GroundFrame::OfPose(pose);
  GlobalPose global;
  global.rotation.resize(joints);
  global.position.resize(joints);
  const double* positions = pose + PosePositionOffset();
  const double* rotations = pose + PoseRotationOffset(joints);
  for (int j = 0; j < joints; ++j) {
    Vec3 p(positions[3 * j], positions[3 * j + 1], positions[3 * j + 2]);
    global.position[j] = t.yaw * p + t.origin;
    global.rotation[j] = t.yaw * SixDToMatrix(rotations + 6 * j);
  }
  return global;
}

bool FacingDefined(const double* pose, int joints, const FeatureRig& rig) {
  const Mat3 pelvis = SixDToMatrix(pose + PoseRotationOffset(joints) + 6 * rig.pelvis);
  return FacingDefined(Vec3(pelvis.col(rig.forward.axis)));  // the sign does not matter here
}

bool FacingDefined(const Vec3& forward) {
  return std::hypot(forward.x(), forward.z()) >= kFacingDefinedHorizontal;
}

void VelocityOf(const double* pose_a, const double* pose_b, int joints, double fps,
                double* velocity_out) {
  const GroundFrame a = GroundFrame::OfPose(pose_a);
  const GroundFrame b = GroundFrame::OfPose(pose_b);
  const Mat3 inverse_yaw_a = a.yaw.transpose();
  Vec3 root_velocity = inverse_yaw_a * (b.origin - a.origin) * fps;
  velocity_out[0] = root_velocity.x();
  velocity_out[1] = root_velocity.z();
  const double delta = WrapPi(b.theta - a.theta);
  velocity_out[2] = std::cos(delta);
  velocity_out[3] = std::sin(delta);
  const double* positions_a = pose_a + PosePositionOffset();
  const double* positions_b = pose_b + PosePositionOffset();
  const double* rotations_a = pose_a + PoseRotationOffset(joints);
  const double* rotations_b = pose_b + PoseRotationOffset(joints);
  double* linear = velocity_out + PosePositionOffset();
  double* angular = velocity_out + PoseRotationOffset(joints);
  for (int j = 0; j < joints; ++j) {
    Vec3 pa =
        a.yaw * Vec3(positions_a[3 * j], positions_a[3 * j + 1], positions_a[3 * j + 2]) + a.origin;
    Vec3 pb =
        b.yaw * Vec3(positions_b[3 * j], positions_b[3 * j + 1], positions_b[3 * j + 2]) + b.origin;
    Vec3 v = inverse_yaw_a * (pb - pa) * fps;
    for (int k = 0; k < 3; ++k) linear[3 * j + k] = v[k];
    // G_j(a)^-1 G_j(b) with G = yaw * R_rootspace.
    Mat3 ga = a.yaw * SixDToMatrix(rotations_a + 6 * j);
    Mat3 gb = b.yaw * SixDToMatrix(rotations_b + 6 * j);
    Vec6 six = MatrixTo6D(ga.transpose() * gb);
    for (int k = 0; k < 6; ++k) angular[6 * j + k] = six[k];
  }
}

double WrapPi(double a) {
  double w = std::fmod(a + kPi, 2.0 * kPi);
  if (w <= 0.0) w += 2.0 * kPi;
  return w - kPi;  // in (-π, π]
}

GroundFrame GroundFrame::OfPose(const double* pose) {
  GroundFrame frame;
  frame.origin = Vec3(pose[0], 0.0, pose[1]);
  frame.theta = std::atan2(pose[3], pose[2]);
  frame.yaw = YawRotation(std::cos(frame.theta), std::sin(frame.theta));
  return frame;
}

void CanonicalisePoses(double* poses, int frames, int joints, int anchor) {
  if (anchor < 0 || anchor >= frames) throw Error("features: canonicalisation anchor out of range");
  const int stride = PoseSize(joints);
  const GroundFrame ref = GroundFrame::OfPose(poses + static_cast<size_t>(anchor) * stride);
  const Mat3 inverse_yaw = ref.yaw.transpose();
  for (int f = 0; f < frames; ++f) {
    double* pose = poses + static_cast<size_t>(f) * stride;
    Vec3 r = inverse_yaw * (Vec3(pose[0], 0.0, pose[1]) - ref.origin);
    double theta = WrapPi(std::atan2(pose[3], pose[2]) - ref.theta);
    pose[0] = r.x();
    pose[1] = r.z();
    pose[2] = std::cos(theta);
    pose[3] = std::sin(theta);
  }
}

void WorldOfCanonicalPoses(double* poses, int frames, int joints, const double* anchor_pose) {
  const int stride = PoseSize(joints);
  const GroundFrame anchor = GroundFrame::OfPose(anchor_pose);
  for (int f = 0; f < frames; ++f) {
    double* pose = poses + static_cast<size_t>(f) * stride;
    const Vec3 world = anchor.ToWorld(Vec3(pose[0], 0.0, pose[1]));
    const double theta = WrapPi(std::atan2(pose[3], pose[2]) + anchor.theta);
    pose[0] = world.x();
    pose[1] = world.z();
    pose[2] = std::cos(theta);
    pose[3] = std::sin(theta);
  }
}

ForwardAxis ParseForwardAxis(const std::string& text) {
  std::string axis = text;
  ForwardAxis forward;
  if (!axis.empty() && (axis[0] == '+' || axis[0] == '-')) {
    forward.sign = axis[0] == '-' ? -1 : 1;
    axis = axis.substr(1);
  }
  const char c =
      axis.size() == 1 ? static_cast<char>(std::toupper(static_cast<unsigned char>(axis[0]))) : '?';
  if (c < 'X' || c > 'Z')
    throw Error("forward axis must be one of +X -X +Y -Y +Z -Z, not '" + text + "'");
  forward.axis = c - 'X';
  return forward;
}

std::string FormatForwardAxis(const ForwardAxis& forward) {
  return std::string(forward.sign < 0 ? "-" : "+") + static_cast<char>('X' + forward.axis);
}

}  // namespace silk
