#pragma once

// Root-space pose features of the SILK design (../shared/spec/silk-design.md section 1).
//
// Pose (what a feature stream stores per frame, and the model's output), 9J + 4 values:
//   [0..1]            trajectory position (x, z) on the ground (world, file units)
//   [2..3]            trajectory orientation (cos θ, sin θ), yaw about world +Y
//   [4 .. 4+3J)       joint positions in root space, joint-major (x, y, z)
//   [4+3J .. 4+9J)    joint orientations in root space, 6D (first two matrix columns)
// Root space = world translated by -(x, 0, z) then rotated by R_y(θ)^-1, where R_y(θ) maps
// +X onto the character's forward direction: θ = atan2(-f_z, f_x).
//
// Velocity (the second half of the model input), also 9J + 4 values, from two poses a -> b:
//   [0..1]  R(θ_a)^-1 (r_b - r_a) · fps, ground components (x, z)
//   [2..3]  (cos Δθ, sin Δθ), Δθ = θ_b - θ_a wrapped to (-π, π]
//   [4..)   joint linear velocities R(θ_a)^-1 (p_j(b) - p_j(a)) · fps (world positions)
//   [..)    joint angular velocities: 6D of G_j(a)^-1 G_j(b)
// Model input = [pose, velocity]: 18J + 8 values.

#include <Eigen/Core>
#include <string>
#include <vector>

#include "dataio/fk.h"
#include "dataio/skeleton.h"

namespace silk {

inline int PoseSize(int joints) { return 9 * joints + 4; }
inline int InputSize(int joints) { return 18 * joints + 8; }
inline int PosePositionOffset() { return 4; }
inline int PoseRotationOffset(int joints) { return 4 + 3 * joints; }

// The character's forward direction as a signed local axis of the pelvis (LaFAN1: +Y).
struct ForwardAxis {
  int axis = 1;  // 0 = X, 1 = Y, 2 = Z
  int sign = 1;  // +1 or -1
  bool operator==(const ForwardAxis& other) const {
    return axis == other.axis && sign == other.sign;
  }
  bool operator!=(const ForwardAxis& other) const { return !(*this == other); }
};
// "+Y", "-z", "X" (sign optional, any case) -> the axis; throws silk::Error otherwise.
ForwardAxis ParseForwardAxis(const std::string& text);
std::string FormatForwardAxis(const ForwardAxis& forward);  // "+X", "-Y", ...

// Which joint carries the trajectory and which of its local axes points forward.
struct FeatureRig {
  int pelvis = 0;  // joint index
  ForwardAxis forward;
};

// Pelvis by name (Hips, pelvis, ...; else the first joint with two or more children);
// forward axis: the signed local pelvis axis best aligned, over the clip, with
// (left hip - right hip) x up. Throws silk::Error if it cannot be decided.
FeatureRig DetectFeatureRig(const Motion& motion);
// The pelvis joint alone (by name, else the first joint with two children); -1 if none.
int FindPelvisJoint(const Skeleton& skeleton);
// The same with the pelvis given (a joint index): only the forward axis is detected.
FeatureRig DetectFeatureRig(const Motion& motion, int pelvis);

// Poses of all frames: a frame_count x PoseSize(J) row-major matrix.
using PoseMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
PoseMatrix PosesOf(const Motion& motion, const FeatureRig& rig);
void PoseOfGlobal(const GlobalPose& global, const FeatureRig& rig, double* pose_out);

// Global pose (world rotations via Gram-Schmidt of the 6D, world positions) of one pose.
GlobalPose GlobalPoseOfFeatures(const double* pose, int joints);

// Whether a pose's facing θ is well defined: the pelvis's forward axis at least 30° from the
// vertical, i.e. its horizontal part at least kFacingDefinedHorizontal of its length. θ is the
// direction of that horizontal part, which for a character lying on its back or front is short
// and swings with every small movement of the pelvis. (Chosen from the geometry, not tuned.)
constexpr double kFacingDefinedHorizontal = 0.5;
bool FacingDefined(const double* pose, int joints, const FeatureRig& rig);
// The same test on a forward axis direction (unit length, world or root space).
bool FacingDefined(const Vec3& forward);

// Velocity features from pose a to pose b (see the layout above).
void VelocityOf(const double* pose_a, const double* pose_b, int joints, double fps,
                double* velocity_out);

// The ground-plane frame a pose's trajectory (x, z, cos θ, sin θ) defines: the one definition
// of the root-space transform, world = origin + R_y(θ) local, R_y(θ) (1,0,0) = (cos θ, 0, -sin θ).
struct GroundFrame {
  Vec3 origin;  // (x, 0, z)
  Mat3 yaw;     // R_y(θ)
  double theta = 0;
  static GroundFrame OfPose(const double* pose);
  Vec3 ToWorld(const Vec3& local) const { return yaw * local + origin; }
};
double WrapPi(double angle);  // into (-π, π]

// Moves and turns a run of poses rigidly about the world Y axis so that pose `anchor` has its
// trajectory at the origin facing +X (only the 4 trajectory values change).
void CanonicalisePoses(double* poses, int frames, int joints, int anchor);
// The inverse: poses expressed in the ground frame of `anchor_pose` (a world pose) back to
// the world (only the 4 trajectory values change).
void WorldOfCanonicalPoses(double* poses, int frames, int joints, const double* anchor_pose);

}  // namespace silk
