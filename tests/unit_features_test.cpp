// Root-space features (dataio/features.h) and the way back (dataio/reconstruct.h) on
// hand-built skeletons.

#include <gtest/gtest.h>

#include <cmath>

#include "dataio/features.h"
#include "dataio/fk.h"
#include "dataio/reconstruct.h"
#include "dataio/rotation.h"
#include "lib/util/error.h"

namespace silk {
namespace {

constexpr double kPi = 3.14159265358979323846;

Channel Pos(int axis) { return Channel{false, axis}; }
Channel Rot(int axis) { return Channel{true, axis}; }

Joint MakeJoint(const std::string& name, int parent, Vec3 offset, std::vector<Channel> channels) {
  Joint j;
  j.name = name;
  j.parent = parent;
  j.offset = offset;
  j.channels = std::move(channels);
  return j;
}

// Hips (6 channels ZYX) with two legs (ZYX), a 6-channel spine in Z-X-Y order (as Bandai
// Namco) and a channel-less end joint, hips laid out along the pelvis' local X.
Skeleton TestSkeleton(bool swap_sides = false) {
  const std::vector<Channel> root = {Pos(0), Pos(1), Pos(2), Rot(2), Rot(1), Rot(0)};
  const std::vector<Channel> zyx = {Rot(2), Rot(1), Rot(0)};
  const std::vector<Channel> zxy6 = {Pos(0), Pos(1), Pos(2), Rot(2), Rot(0), Rot(1)};
  const std::string left = swap_sides ? "RightUpLeg" : "LeftUpLeg";
  const std::string right = swap_sides ? "LeftUpLeg" : "RightUpLeg";
  Skeleton s;
  s.joints.push_back(MakeJoint("Hips", -1, Vec3(0, 0, 0), root));
  s.joints.push_back(MakeJoint(left, 0, Vec3(10, 0, 0), zyx));
  s.joints.push_back(MakeJoint("LeftLeg", 1, Vec3(0, -40, 1), zyx));
  s.joints.push_back(MakeJoint("LeftFoot", 2, Vec3(0, -38, -1), zyx));
  s.joints.push_back(MakeJoint(right, 0, Vec3(-10, 0, 0), zyx));
  s.joints.push_back(MakeJoint("RightLeg", 4, Vec3(0, -40, 1), zyx));
  s.joints.push_back(MakeJoint("RightFoot", 5, Vec3(0, -38, -1), zyx));
  s.joints.push_back(MakeJoint("Spine", 0, Vec3(0, 12, 0), zxy6));
  s.joints.push_back(MakeJoint("Head", 7, Vec3(0, 30, 2), {}));
  s.joints.back().end_site = Vec3(0, 10, 0);
  return s;
}

// A motion whose pelvis turns and moves; the pelvis' local +Y faces forward when its
// rotation is Rx(-90) (local Y -> world Z ... see DetectsForwardAxis).
Motion TestMotion(int frames, bool swap_sides = false) {
  Motion m;
  m.skeleton = TestSkeleton(swap_sides);
  m.frame_time = 1.0 / 30.0;
  m.frame_count = frames;
  const int channels = m.skeleton.channel_count();
  m.values.assign(static_cast<size_t>(frames) * channels, 0.0);
  for (int f = 0; f < frames; ++f) {
    double* v = m.frame(f);
    const double t = f / 30.0;
    // Hips: position, rotation Z Y X = (5 sin t, 40 t, 90 + 3 cos t): local +Y ends up
    // horizontal (Rx(90) maps +Y to +Z), turned by the yaw.
    v[0] = 100 * t;
    v[1] = 90 + std::sin(3 * t);
    v[2] = -50 + 20 * t;
    v[3] = 5 * std::sin(t);
    v[4] = 40 * t;
    v[5] = 90 + 3 * std::cos(t);
    for (int c = 6; c < channels; ++c) v[c] = 20 * std::sin(0.7 * c + 2 * t);
    // The spine's position channels: its OFFSET plus a small stretch.
    const int spine = m.skeleton.channel_offsets()[7];
    v[spine + 0] = 0.5 * std::sin(t);
    v[spine + 1] = 12 + 0.2 * t;
    v[spine + 2] = 0.0;
  }
  return m;
}

double MaxPositionError(const Motion& a, const Motion& b) {
  double worst = 0;
  for (int f = 0; f < a.frame_count; ++f) {
    GlobalPose ga = GlobalPoseOf(a, f);
    GlobalPose gb = GlobalPoseOf(b, f);
    for (size_t j = 0; j < ga.position.size(); ++j) {
      worst = std::max(worst, (ga.position[j] - gb.position[j]).norm());
    }
  }
  return worst;
}

TEST(FeatureRig, DetectsPelvisAndForwardAxis) {
  FeatureRig rig = DetectFeatureRig(TestMotion(20));
  EXPECT_EQ(rig.pelvis, 0);
  // Hips rotation Rz Ry Rx(90): Rx(90) maps local +Y onto world +Z = (left - right) x up.
  EXPECT_EQ(rig.forward.axis, 1);
  EXPECT_EQ(rig.forward.sign, 1);
  FeatureRig swapped = DetectFeatureRig(TestMotion(20, /*swap_sides=*/true));
  EXPECT_EQ(swapped.forward.axis, 1);
  EXPECT_EQ(swapped.forward.sign, -1);
}

TEST(FeatureRig, PelvisUnderAnAnimatedRootAndMissingHipsFail) {
  Motion m = TestMotion(5);
  // Put a "joint_Root" above, as in Bandai Namco: the pelvis is found by name, not as root.
  Skeleton s;
  s.joints.push_back(MakeJoint("joint_Root", -1, Vec3::Zero(), {Pos(0), Pos(1), Pos(2)}));
  for (Joint j : m.skeleton.joints) {
    j.parent += 1;
    s.joints.push_back(j);
  }
  Motion wrapped;
  wrapped.skeleton = s;
  wrapped.frame_count = m.frame_count;
  const int old_channels = m.skeleton.channel_count();
  for (int f = 0; f < m.frame_count; ++f) {
    wrapped.values.insert(wrapped.values.end(), {1.0, 2.0, 3.0});
    wrapped.values.insert(wrapped.values.end(), m.frame(f), m.frame(f) + old_channels);
  }
  FeatureRig rig = DetectFeatureRig(wrapped);
  EXPECT_EQ(rig.pelvis, 1);
  EXPECT_EQ(rig.forward.axis, 1);

  Motion unnamed = TestMotion(5);
  unnamed.skeleton.joints[1].name = "a";
  unnamed.skeleton.joints[4].name = "b";
  EXPECT_THROW(DetectFeatureRig(unnamed), Error);
}

TEST(Features, TrajectoryAndRootSpaceOfAKnownPose) {
  // One joint at (3, 90, 5) whose local +Y faces world +Z: R = Rx(90).
  GlobalPose g;
  g.rotation = {AxisRotation(0, kPi / 2)};
  g.position = {Vec3(3, 90, 5)};
  FeatureRig rig{0, 1, 1};
  std::vector<double> pose(PoseSize(1));
  PoseOfGlobal(g, rig, pose.data());
  // R_y(θ) maps +X onto +Z: θ = -90°.
  EXPECT_NEAR(pose[0], 3, 1e-12);
  EXPECT_NEAR(pose[1], 5, 1e-12);
  EXPECT_NEAR(pose[2], 0, 1e-12);
  EXPECT_NEAR(pose[3], -1, 1e-12);
  EXPECT_NEAR(pose[4], 0, 1e-12);
  EXPECT_NEAR(pose[5], 90, 1e-12);
  EXPECT_NEAR(pose[6], 0, 1e-12);
  // Root space: forward (local +Y) is +X, so the matrix's column 1 is (1, 0, 0).
  Mat3 root_space = SixDToMatrix(pose.data() + PoseRotationOffset(1));
  EXPECT_TRUE(root_space.col(1).isApprox(Vec3(1, 0, 0), 1e-12));
  EXPECT_TRUE(root_space.col(0).isApprox(Vec3(0, 0, 1), 1e-12) ||
              root_space.col(0).isApprox(Vec3(0, 0, -1), 1e-12));
}

TEST(Features, GlobalPoseOfFeaturesInvertsPosesOf) {
  Motion m = TestMotion(30);
  FeatureRig rig = DetectFeatureRig(m);
  PoseMatrix poses = PosesOf(m, rig);
  ASSERT_EQ(poses.rows(), 30);
  ASSERT_EQ(poses.cols(), PoseSize(9));
  for (int f = 0; f < 30; ++f) {
    GlobalPose expected = GlobalPoseOf(m, f);
    GlobalPose got = GlobalPoseOfFeatures(poses.row(f).data(), 9);
    // The pelvis sits on the trajectory: root-space x and z are zero.
    EXPECT_NEAR(poses(f, 4), 0, 1e-9);
    EXPECT_NEAR(poses(f, 6), 0, 1e-9);
    for (int j = 0; j < 9; ++j) {
      EXPECT_LT((got.position[j] - expected.position[j]).norm(), 1e-10);
      EXPECT_LT((got.rotation[j] - expected.rotation[j]).norm(), 1e-12);
    }
  }
}

// A hand-made pose: trajectory (x, z, θ) and per joint a root-space position and rotation.
std::vector<double> HandPose(double x, double z, double theta, const std::vector<Vec3>& positions,
                             const std::vector<Mat3>& rotations) {
  const int joints = static_cast<int>(positions.size());
  std::vector<double> pose(PoseSize(joints));
  pose[0] = x;
  pose[1] = z;
  pose[2] = std::cos(theta);
  pose[3] = std::sin(theta);
  for (int j = 0; j < joints; ++j) {
    for (int k = 0; k < 3; ++k) pose[4 + 3 * j + k] = positions[j][k];
    Vec6 six = MatrixTo6D(rotations[j]);
    for (int k = 0; k < 6; ++k) pose[PoseRotationOffset(joints) + 6 * j + k] = six[k];
  }
  return pose;
}

const std::vector<Vec3> kPositions = {Vec3(0, 90, 0), Vec3(10, 50, -3)};
const std::vector<Mat3> kRotations = {AxisRotation(0, 0.3), AxisRotation(2, -0.8)};

TEST(Velocity, PureTranslation) {
  const double theta = 0.6;
  auto a = HandPose(1, 2, theta, kPositions, kRotations);
  auto b = HandPose(1 + 0.3, 2 - 0.4, theta, kPositions, kRotations);
  std::vector<double> v(PoseSize(2));
  VelocityOf(a.data(), b.data(), 2, 30.0, v.data());
  // R_y(θ)^-1 (0.3, 0, -0.4) · 30.
  const double c = std::cos(theta), s = std::sin(theta);
  const double vx = (c * 0.3 - s * (-0.4)) * 30, vz = (s * 0.3 + c * (-0.4)) * 30;
  EXPECT_NEAR(v[0], vx, 1e-12);
  EXPECT_NEAR(v[1], vz, 1e-12);
  EXPECT_NEAR(v[2], 1, 1e-12);
  EXPECT_NEAR(v[3], 0, 1e-12);
  for (int j = 0; j < 2; ++j) {
    EXPECT_NEAR(v[4 + 3 * j], vx, 1e-10);
    EXPECT_NEAR(v[5 + 3 * j], 0, 1e-10);
    EXPECT_NEAR(v[6 + 3 * j], vz, 1e-10);
    const double* six = v.data() + PoseRotationOffset(2) + 6 * j;
    EXPECT_TRUE(SixDToMatrix(six).isApprox(Mat3::Identity(), 1e-12));
  }
}

TEST(Velocity, PureYawWrapsAroundPi) {
  // From θ = 170° to θ = -170°: Δθ = +20°, not -340°.
  const double ta = 170 * kPi / 180, tb = -170 * kPi / 180;
  auto a = HandPose(5, -7, ta, kPositions, kRotations);
  auto b = HandPose(5, -7, tb, kPositions, kRotations);
  std::vector<double> v(PoseSize(2));
  VelocityOf(a.data(), b.data(), 2, 30.0, v.data());
  EXPECT_NEAR(v[0], 0, 1e-12);
  EXPECT_NEAR(v[1], 0, 1e-12);
  EXPECT_NEAR(v[2], std::cos(20 * kPi / 180), 1e-12);
  EXPECT_NEAR(v[3], std::sin(20 * kPi / 180), 1e-12);
  const Mat3 turn = AxisRotation(1, 20 * kPi / 180);
  for (int j = 0; j < 2; ++j) {
    // Linear: R_a^-1 (R_b p - R_a p) = (R_y(Δθ) - I) p in a's root frame.
    Vec3 expected = (turn - Mat3::Identity()) * kPositions[j] * 30.0;
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(v[4 + 3 * j + k], expected[k], 1e-9);
    // Angular: G_a^-1 G_b = R_j^T R_y(Δθ) R_j.
    Mat3 angular = SixDToMatrix(v.data() + PoseRotationOffset(2) + 6 * j);
    EXPECT_TRUE(angular.isApprox(kRotations[j].transpose() * turn * kRotations[j], 1e-12));
  }
}

TEST(Velocity, JointRotatingAtAKnownRate) {
  // Joint 1 turns about its own local X at 2 rad/s; at 30 fps that is 1/15 rad per frame.
  const double rate = 2.0, fps = 30.0, t = 0.4;
  auto a =
      HandPose(0, 0, 0.2, kPositions, {kRotations[0], kRotations[1] * AxisRotation(0, rate * t)});
  auto b = HandPose(0, 0, 0.2, kPositions,
                    {kRotations[0], kRotations[1] * AxisRotation(0, rate * (t + 1 / fps))});
  std::vector<double> v(PoseSize(2));
  VelocityOf(a.data(), b.data(), 2, fps, v.data());
  Mat3 angular = SixDToMatrix(v.data() + PoseRotationOffset(2) + 6);
  EXPECT_TRUE(angular.isApprox(AxisRotation(0, rate / fps), 1e-12));
  Mat3 still = SixDToMatrix(v.data() + PoseRotationOffset(2));
  EXPECT_TRUE(still.isApprox(Mat3::Identity(), 1e-12));
  for (int k = 4; k < PoseRotationOffset(2); ++k) EXPECT_NEAR(v[k], 0, 1e-10);
}

TEST(Features, CanonicalisePosesPutsTheAnchorAtTheOriginFacingX) {
  Motion m = TestMotion(12);
  PoseMatrix poses = PosesOf(m, DetectFeatureRig(m));
  PoseMatrix canonical = poses;
  CanonicalisePoses(canonical.data(), 12, 9, 9);
  EXPECT_NEAR(canonical(9, 0), 0, 1e-12);
  EXPECT_NEAR(canonical(9, 1), 0, 1e-12);
  EXPECT_NEAR(canonical(9, 2), 1, 1e-12);
  EXPECT_NEAR(canonical(9, 3), 0, 1e-12);
  // A rigid motion of the whole clip: velocities are unchanged, joint features untouched.
  std::vector<double> before(PoseSize(9)), after(PoseSize(9));
  for (int f = 0; f + 1 < 12; ++f) {
    VelocityOf(poses.row(f).data(), poses.row(f + 1).data(), 9, 30, before.data());
    VelocityOf(canonical.row(f).data(), canonical.row(f + 1).data(), 9, 30, after.data());
    for (int k = 0; k < PoseSize(9); ++k) EXPECT_NEAR(before[k], after[k], 1e-9);
    for (int k = 4; k < PoseSize(9); ++k) EXPECT_EQ(poses(f, k), canonical(f, k));
  }
}

TEST(Reconstruct, RoundTripReproducesEveryJointPosition) {
  Motion m = TestMotion(40);
  FeatureRig rig = DetectFeatureRig(m);
  PoseMatrix poses = PosesOf(m, rig);
  for (IkMode mode : {IkMode::kNone, IkMode::kLegs}) {
    ReconstructOptions options;
    options.ik_chains = FindIkChains(m.skeleton, mode);
    Motion back = MotionOfPoses(poses, m.skeleton, m.frame_time, options);
    EXPECT_TRUE(back.skeleton == m.skeleton);
    EXPECT_EQ(back.frame_count, 40);
    EXPECT_LT(MaxPositionError(m, back), 1e-9);
    // Local rotations agree too (the Euler triples may differ by equivalent solutions).
    for (int f = 0; f < 40; ++f) {
      LocalPose la = LocalPoseOf(m, f), lb = LocalPoseOf(back, f);
      for (int j = 0; j < 9; ++j) {
        EXPECT_LT((la.rotation[j] - lb.rotation[j]).norm(), 1e-9);
        EXPECT_LT((la.translation[j] - lb.translation[j]).norm(), 1e-9);
      }
    }
  }
}

TEST(Reconstruct, EulerCurvesStayContinuousAndFollowTheSeed) {
  Motion m = TestMotion(40);
  // The hips' yaw channel runs past 180 degrees: 40 t with t up to 1.3 s is fine, so make it
  // spin: 400 degrees per second reaches 520.
  const int channels = m.skeleton.channel_count();
  for (int f = 0; f < 40; ++f)
    m.frame(f)[4] = 400.0 * f / 30.0 + 370.5;  // avoids the exact gimbal lock at 450
  PoseMatrix poses = PosesOf(m, DetectFeatureRig(m));
  ReconstructOptions options;
  options.seed_channels.assign(m.frame(0), m.frame(0) + channels);
  Motion back = MotionOfPoses(poses, m.skeleton, m.frame_time, options);
  for (int f = 0; f < 40; ++f) {
    for (int c = 0; c < channels; ++c) EXPECT_NEAR(back.frame(f)[c], m.frame(f)[c], 1e-8);
  }
  // Without a seed the first frame is the principal solution, then continuous.
  Motion free = MotionOfPoses(poses, m.skeleton, m.frame_time);
  EXPECT_NEAR(free.frame(0)[4], 10.5, 1e-8);
  for (int f = 1; f < 40; ++f) EXPECT_LT(std::abs(free.frame(f)[4] - free.frame(f - 1)[4]), 20);
  EXPECT_LT(MaxPositionError(m, free), 1e-9);
}

TEST(Reconstruct, WrongPoseWidthIsAnError) {
  Motion m = TestMotion(3);
  PoseMatrix poses = PoseMatrix::Zero(3, PoseSize(8));
  EXPECT_THROW(MotionOfPoses(poses, m.skeleton, m.frame_time), Error);
}

}  // namespace
}  // namespace silk
