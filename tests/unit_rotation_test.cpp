// Rotation math, Skeleton helpers and forward kinematics against hand-computed vectors
// (spec/lafan1-benchmark.md section 6.1-6.4).

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "dataio/fk.h"
#include "dataio/rotation.h"
#include "dataio/skeleton.h"
#include "lib/util/error.h"

namespace silk {
namespace {

const std::vector<int> kZYX = {2, 1, 0};

void ExpectQuatNear(const Quat& q, double w, double x, double y, double z, double tol) {
  EXPECT_NEAR(q.w(), w, tol);
  EXPECT_NEAR(q.x(), x, tol);
  EXPECT_NEAR(q.y(), y, tol);
  EXPECT_NEAR(q.z(), z, tol);
}

Quat AxisQuat(int axis, double degrees) {
  return Quat(Eigen::AngleAxisd(degrees * M_PI / 180.0, Vec3::Unit(axis)));
}

TEST(Rotation, AxisRotationIsRightHanded) {
  const Mat3 rz = AxisRotation(2, M_PI / 2);
  EXPECT_TRUE((rz * Vec3::UnitX()).isApprox(Vec3::UnitY(), 1e-15));
  const Mat3 rx = AxisRotation(0, M_PI / 2);
  EXPECT_TRUE((rx * Vec3::UnitY()).isApprox(Vec3::UnitZ(), 1e-15));
  const Mat3 ry = AxisRotation(1, M_PI / 2);
  EXPECT_TRUE((ry * Vec3::UnitZ()).isApprox(Vec3::UnitX(), 1e-15));
}

TEST(Rotation, EulerToQuatTable) {
  struct Row {
    double zyx[3];
    double q[4];
  };
  const Row rows[] = {
      {{90, 0, 0}, {0.70710678, 0, 0, 0.70710678}},
      {{0, 90, 0}, {0.70710678, 0, 0.70710678, 0}},
      {{0, 0, 90}, {0.70710678, 0.70710678, 0, 0}},
      {{30, 45, 60}, {0.82236317, 0.36042341, 0.43967974, 0.02226003}},
      {{-120.5, 10.25, 170}, {-0.0341849, 0.4991114, -0.85757406, -0.1195238}},
  };
  for (const Row& row : rows) {
    const Quat q = EulerToQuat(kZYX, row.zyx);
    ExpectQuatNear(q, row.q[0], row.q[1], row.q[2], row.q[3], 1e-7);
    // The matrix path gives the same rotation (up to the quaternion sign).
    const Quat from_matrix = MatrixToQuat(EulerToMatrix(kZYX, row.zyx));
    EXPECT_NEAR(std::abs(from_matrix.dot(q)), 1.0, 1e-12);
  }
}

TEST(Rotation, MatrixOf30_45_60) {
  const double zyx[3] = {30, 45, 60};
  const Mat3 r = EulerToMatrix(kZYX, zyx);
  Mat3 expected;
  expected << 0.61237244, 0.28033009, 0.73919892, 0.35355339, 0.73919892, -0.5732233, -0.70710678,
      0.61237244, 0.35355339;
  EXPECT_LT((r - expected).cwiseAbs().maxCoeff(), 1e-8);
  EXPECT_TRUE((r * Vec3::UnitX()).isApprox(Vec3(0.61237244, 0.35355339, -0.70710678), 1e-8));
  EXPECT_TRUE((r * Vec3::UnitY()).isApprox(Vec3(0.28033009, 0.73919892, 0.61237244), 1e-8));
  EXPECT_LT((QuatToMatrix(MatrixToQuat(r)) - r).cwiseAbs().maxCoeff(), 1e-14);
}

TEST(Rotation, HamiltonProduct) {
  const Quat q = AxisQuat(2, 90) * AxisQuat(0, 90);
  ExpectQuatNear(q, 0.5, 0.5, 0.5, 0.5, 1e-12);
  EXPECT_TRUE((q * Vec3::UnitY()).isApprox(Vec3::UnitZ(), 1e-12));
  EXPECT_TRUE((QuatToMatrix(q) * Vec3::UnitY()).isApprox(Vec3::UnitZ(), 1e-12));
}

TEST(Rotation, SlerpCases) {
  const Quat identity = Quat::Identity();
  const Quat y90 = AxisQuat(1, 90);
  ExpectQuatNear(Slerp(identity, y90, 0.5), 0.92387953, 0, 0.38268343, 0, 1e-8);
  const Quat minus_y90(-y90.w(), -y90.x(), -y90.y(), -y90.z());
  ExpectQuatNear(Slerp(identity, minus_y90, 0.5), 0.92387953, 0, 0.38268343, 0, 1e-8);
  ExpectQuatNear(Slerp(identity, y90, 0.0), 1, 0, 0, 0, 1e-12);
  ExpectQuatNear(Slerp(identity, y90, 1.0), y90.w(), 0, y90.y(), 0, 1e-12);
  // Close quaternions take the linear branch (1 - dot < 0.01) and stay unit length.
  const Quat y5 = AxisQuat(1, 5);
  const Quat mid = Slerp(identity, y5, 0.5);
  EXPECT_NEAR(mid.norm(), 1.0, 1e-15);
  ExpectQuatNear(mid, AxisQuat(1, 2.5).w(), 0, AxisQuat(1, 2.5).y(), 0, 1e-6);
  // Unnormalised inputs are normalised first.
  const Quat scaled(2.0 * y90.w(), 0, 2.0 * y90.y(), 0);
  ExpectQuatNear(Slerp(identity, scaled, 0.5), 0.92387953, 0, 0.38268343, 0, 1e-8);
}

TEST(Rotation, RoundTripAllSixOrders) {
  const std::vector<std::vector<int>> orders = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2},
                                                {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> any(-180.0, 180.0);
  std::uniform_real_distribution<double> middle(-89.0, 89.0);
  for (const auto& order : orders) {
    for (int trial = 0; trial < 500; ++trial) {
      const double angles[3] = {any(rng), middle(rng), any(rng)};
      const Mat3 r = EulerToMatrix(order, angles);
      double back[3];
      MatrixToEuler(r, order, back);
      EXPECT_LT((EulerToMatrix(order, back) - r).cwiseAbs().maxCoeff(), 1e-12);
      for (int t = 0; t < 3; ++t) EXPECT_NEAR(back[t], angles[t], 1e-8);
      // The other solution, shifted by multiples of 360: the same rotation.
      const double wide[3] = {angles[0] + 900, 180 - angles[1], angles[2] - 540};
      const Mat3 r_wide = EulerToMatrix(order, wide);
      MatrixToEuler(r_wide, order, back);
      EXPECT_LT((EulerToMatrix(order, back) - r_wide).cwiseAbs().maxCoeff(), 1e-12);
      // With the original angles as the previous frame, the original angles come back.
      MatrixToEuler(r_wide, order, back, angles);
      for (int t = 0; t < 3; ++t) EXPECT_NEAR(back[t], angles[t], 1e-8);
    }
  }
}

TEST(Rotation, OneAndTwoAxisOrders) {
  const double one[1] = {-150.0};
  double back[3];
  MatrixToEuler(EulerToMatrix({1}, one), {1}, back);
  EXPECT_NEAR(back[0], -150.0, 1e-10);
  const double prev_one[1] = {200.0};
  MatrixToEuler(EulerToMatrix({1}, one), {1}, back, prev_one);
  EXPECT_NEAR(back[0], 210.0, 1e-10);
  for (const std::vector<int>& order : std::vector<std::vector<int>>{{2, 0}, {0, 1}, {1, 2}}) {
    const double two[2] = {120.0, -35.0};
    const Mat3 r = EulerToMatrix(order, two);
    MatrixToEuler(r, order, back);
    EXPECT_NEAR(back[0], 120.0, 1e-10);
    EXPECT_NEAR(back[1], -35.0, 1e-10);
  }
}

TEST(Rotation, ContinuityAcross180) {
  // A yaw sweeping through +-180 with a constant pitch/roll stays continuous (no 360 jump).
  double previous[3] = {0, 0, 0};
  bool have_previous = false;
  for (int f = 0; f <= 80; ++f) {
    const double truth[3] = {150.0 + f, 20.0 + f, -170.0 - f};
    const Mat3 r = EulerToMatrix(kZYX, truth);
    double angles[3];
    MatrixToEuler(r, kZYX, angles, have_previous ? previous : nullptr);
    EXPECT_LT((EulerToMatrix(kZYX, angles) - r).cwiseAbs().maxCoeff(), 1e-12);
    if (have_previous) {
      for (int t = 0; t < 3; ++t) EXPECT_LT(std::abs(angles[t] - previous[t]), 3.0) << f;
    }
    std::copy(angles, angles + 3, previous);
    have_previous = true;
  }
  // The middle angle passed 90 degrees (gimbal lock at f = 70): the continuous branch kept
  // following the original curves instead of flipping to the principal solution.
  EXPECT_NEAR(previous[0], 230.0, 1e-6);
  EXPECT_NEAR(previous[1], 100.0, 1e-6);
  EXPECT_NEAR(previous[2], -250.0, 1e-6);
}

TEST(Rotation, GimbalLock) {
  const double locked[3] = {40.0, 90.0, 25.0};
  const Mat3 r = EulerToMatrix(kZYX, locked);
  double back[3];
  MatrixToEuler(r, kZYX, back);
  EXPECT_LT((EulerToMatrix(kZYX, back) - r).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_TRUE(std::isfinite(back[0]) && std::isfinite(back[1]) && std::isfinite(back[2]));
  // With a previous frame the last angle keeps its value; the first absorbs the rest.
  const double previous[3] = {38.0, 89.0, 25.0};
  MatrixToEuler(r, kZYX, back, previous);
  EXPECT_LT((EulerToMatrix(kZYX, back) - r).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_NEAR(back[0], 40.0, 1e-6);
  EXPECT_NEAR(back[1], 90.0, 1e-6);
  EXPECT_NEAR(back[2], 25.0, 1e-6);
}

TEST(Rotation, RejectsNonTaitBryanOrders) {
  double back[3];
  EXPECT_THROW(MatrixToEuler(Mat3::Identity(), {2, 2, 0}, back), Error);
  EXPECT_THROW(MatrixToEuler(Mat3::Identity(), {0, 1, 3}, back), Error);
}

TEST(Rotation, SixD) {
  const double angles[3] = {30, 45, 60};
  const Mat3 r = EulerToMatrix(kZYX, angles);
  const Vec6 six = MatrixTo6D(r);
  EXPECT_DOUBLE_EQ(six[0], r(0, 0));
  EXPECT_DOUBLE_EQ(six[1], r(1, 0));
  EXPECT_DOUBLE_EQ(six[2], r(2, 0));
  EXPECT_DOUBLE_EQ(six[3], r(0, 1));
  EXPECT_DOUBLE_EQ(six[5], r(2, 1));
  EXPECT_LT((SixDToMatrix(six.data()) - r).cwiseAbs().maxCoeff(), 1e-15);
  // Gram-Schmidt of a scaled, skewed pair: c0 = a/|a|, c1 orthogonalised, c2 = c0 x c1.
  const double skewed[6] = {2, 0, 0, 1, 3, 0};
  const Mat3 m = SixDToMatrix(skewed);
  EXPECT_TRUE(m.isApprox(Mat3::Identity(), 1e-15));
  const double degenerate[6] = {0, 0, 0, 0, 0, 0};
  const Mat3 d = SixDToMatrix(degenerate);
  EXPECT_LT((d.transpose() * d - Mat3::Identity()).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_NEAR(d.determinant(), 1.0, 1e-12);
}

Motion TwoJointMotion() {
  Motion motion;
  Joint root;
  root.name = "Root";
  root.offset = Vec3(1, 2, 3);
  root.channels = {{false, 0}, {false, 1}, {false, 2}, {true, 2}, {true, 1}, {true, 0}};
  Joint child;
  child.name = "Child";
  child.parent = 0;
  child.offset = Vec3(0, 10, 0);
  child.channels = {{true, 0}, {false, 1}};  // rotation then a position channel on a non-root
  child.end_site = Vec3(0, 5, 0);
  motion.skeleton.joints = {root, child};
  motion.frame_count = 1;
  motion.values = {5, 6, 7, 90, 0, 0, 90, 20};
  return motion;
}

TEST(Skeleton, Helpers) {
  const Motion motion = TwoJointMotion();
  const Skeleton& s = motion.skeleton;
  EXPECT_EQ(s.channel_count(), 8);
  EXPECT_EQ(s.channel_offsets(), (std::vector<int>{0, 6}));
  EXPECT_EQ(s.find("Child"), 1);
  EXPECT_EQ(s.find("child"), -1);
  EXPECT_EQ(s.children(0), (std::vector<int>{1}));
  EXPECT_TRUE(s.children(1).empty());
  EXPECT_EQ(s.rotation_order(0), (std::vector<int>{2, 1, 0}));
  EXPECT_EQ(s.rotation_order(1), (std::vector<int>{0}));
  Skeleton other = s;
  EXPECT_TRUE(other == s);
  other.joints[1].offset.x() += 4e-7;  // below the writer's precision
  EXPECT_TRUE(other == s);
  other.joints[1].offset.x() += 1e-3;
  EXPECT_FALSE(other == s);
  other = s;
  other.joints[1].channels[0].axis = 1;
  EXPECT_FALSE(other == s);
  other = s;
  other.joints[1].end_site.reset();
  EXPECT_FALSE(other == s);
}

// Names and parents make the joint tree; offsets and channels may differ between actors.
TEST(Skeleton, JointTreeDifferenceAndTheMismatchMessage) {
  const Skeleton s = TwoJointMotion().skeleton;
  Skeleton other = s;
  other.joints[1].offset.x() += 3;
  other.joints[1].channels.pop_back();
  EXPECT_TRUE(SameJointTree(s, other));
  EXPECT_EQ(JointTreeDifference(s, other), "");
  EXPECT_EQ(SkeletonMismatch("b.bvh", other, "a.bvh", s), "");

  other.joints[1].name = "Kid";
  EXPECT_FALSE(SameJointTree(s, other));
  EXPECT_EQ(JointTreeDifference(s, other), "joint 1 is 'Kid' instead of 'Child'");
  EXPECT_EQ(SkeletonMismatch("b.bvh", other, "a.bvh", s),
            "b.bvh: another skeleton than a.bvh: joint 1 is 'Kid' instead of 'Child'");
  other = s;
  other.joints[1].parent = -1;
  EXPECT_EQ(SkeletonMismatch("b.bvh", other, "the model's", s),
            "b.bvh: another skeleton than the model's: joint 1 'Child' has parent -1 instead of 0");
  other = s;
  other.joints.pop_back();
  EXPECT_EQ(SkeletonMismatch("b.bvh", other, "a.bvh", s),
            "b.bvh: another skeleton than a.bvh: 1 joint instead of 2");
}

TEST(ForwardKinematics, TwoJoints) {
  const Motion motion = TwoJointMotion();
  const LocalPose local = LocalPoseOf(motion, 0);
  EXPECT_TRUE(local.translation[0].isApprox(Vec3(5, 6, 7)));
  EXPECT_TRUE(local.translation[1].isApprox(Vec3(0, 20, 0)));  // Yposition replaces OFFSET.y
  const GlobalPose global = GlobalPoseOf(motion, 0);
  // Root yaws 90 about Z: the child's local +Y (length 20) points along world -X.
  EXPECT_LT((global.position[0] - Vec3(5, 6, 7)).norm(), 1e-12);
  EXPECT_LT((global.position[1] - Vec3(5 - 20, 6, 7)).norm(), 1e-12);
  const Mat3 expected = AxisRotation(2, M_PI / 2) * AxisRotation(0, M_PI / 2);
  EXPECT_LT((global.rotation[1] - expected).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_THROW(LocalPoseOf(motion, 1), Error);
}

}  // namespace
}  // namespace silk
