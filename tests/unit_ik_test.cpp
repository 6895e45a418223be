// Analytic two-bone IK (dataio/ik.h) on hand-built legs, bent, straight and nearly straight,
// alone and through a float32 feature stream (MotionOfPoses).

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "dataio/feature_stream.h"
#include "dataio/features.h"
#include "dataio/fk.h"
#include "dataio/ik.h"
#include "dataio/reconstruct.h"
#include "dataio/rotation.h"
#include "lib/util/error.h"

namespace silk {
namespace {

Joint MakeJoint(const std::string& name, int parent, Vec3 offset) {
  Joint j;
  j.name = name;
  j.parent = parent;
  j.offset = offset;
  j.channels = {Channel{true, 2}, Channel{true, 1}, Channel{true, 0}};
  return j;
}

Skeleton Leg(const std::vector<std::string>& names) {
  Skeleton s;
  s.joints.push_back(MakeJoint(names[0], -1, Vec3(0, 95, 0)));
  s.joints.back().channels.insert(s.joints.back().channels.begin(),
                                  {Channel{false, 0}, Channel{false, 1}, Channel{false, 2}});
  s.joints.push_back(MakeJoint(names[1], 0, Vec3(9, -3, 0)));
  s.joints.push_back(MakeJoint(names[2], 1, Vec3(0, -42, 1)));
  s.joints.push_back(MakeJoint(names[3], 2, Vec3(0, -39, -2)));
  s.joints.push_back(MakeJoint(names[4], 3, Vec3(0, -6, 12)));
  return s;
}

const std::vector<std::string> kLafanNames = {"Hips", "LeftUpLeg", "LeftLeg", "LeftFoot",
                                              "LeftToe"};

// A bent leg: hip flexed, knee bent, foot turned.
GlobalPose BentLeg(const Skeleton& s) {
  LocalPose local;
  local.rotation = {AxisRotation(1, 0.4), AxisRotation(0, -0.5) * AxisRotation(2, 0.1),
                    AxisRotation(0, 0.9), AxisRotation(0, -0.3) * AxisRotation(1, 0.2),
                    AxisRotation(0, 0.1)};
  local.translation.clear();
  for (const Joint& j : s.joints) local.translation.push_back(j.offset);
  return ForwardKinematics(s, local);
}

const IkChain kChain{1, 2, 3};

TEST(Ik, ReachesAPerturbedTargetKeepingLengthsAndEndRotation) {
  Skeleton s = Leg(kLafanNames);
  GlobalPose before = BentLeg(s);
  GlobalPose pose = before;
  const Vec3 target = before.position[3] + Vec3(3, 2, -4);
  SolveTwoBoneIk(s, kChain, target, before.position[2], pose);
  EXPECT_LT((pose.position[3] - target).norm(), 1e-3);
  EXPECT_LT((pose.position[3] - target).norm(), 1e-10);
  // The hip stays, bone lengths stay, the foot keeps its world rotation, the toe follows.
  EXPECT_EQ(pose.position[1], before.position[1]);
  EXPECT_NEAR((pose.position[2] - pose.position[1]).norm(), s.joints[2].offset.norm(), 1e-10);
  EXPECT_NEAR((pose.position[3] - pose.position[2]).norm(), s.joints[3].offset.norm(), 1e-10);
  EXPECT_LT((pose.rotation[3] - before.rotation[3]).norm(), 1e-12);
  EXPECT_LT((pose.position[4] - (target + before.position[4] - before.position[3])).norm(), 1e-10);
  // The result is a real pose: its local rotations through FK give the same positions.
  LocalPose local;
  for (int j = 0; j < 5; ++j) {
    int p = s.joints[j].parent;
    local.rotation.push_back(p < 0 ? pose.rotation[j]
                                   : Mat3(pose.rotation[p].transpose() * pose.rotation[j]));
    local.translation.push_back(s.joints[j].offset);
  }
  GlobalPose fk = ForwardKinematics(s, local);
  for (int j = 0; j < 5; ++j) EXPECT_LT((fk.position[j] - pose.position[j]).norm(), 1e-10);
}

TEST(Ik, KneeStaysInThePlaneOfHipTargetAndPole) {
  Skeleton s = Leg(kLafanNames);
  GlobalPose pose = BentLeg(s);
  const Vec3 hip = pose.position[1];
  const Vec3 target = pose.position[3] + Vec3(-5, 6, 2);
  const Vec3 pole = pose.position[2] + Vec3(0, 0, 20);  // knee pointing further forward
  SolveTwoBoneIk(s, kChain, target, pole, pose);
  const Vec3 normal = (target - hip).cross(pole - hip).normalized();
  EXPECT_NEAR((pose.position[2] - hip).dot(normal), 0, 1e-10);
  // On the pole's side of the hip-target line.
  const Vec3 u = (target - hip).normalized();
  const Vec3 knee_side = (pose.position[2] - hip) - (pose.position[2] - hip).dot(u) * u;
  const Vec3 pole_side = (pole - hip) - (pole - hip).dot(u) * u;
  EXPECT_GT(knee_side.dot(pole_side), 0);
}

TEST(Ik, UnreachableTargetStretchesTheLegTowardsIt) {
  Skeleton s = Leg(kLafanNames);
  GlobalPose pose = BentLeg(s);
  const Vec3 hip = pose.position[1];
  const Vec3 target = hip + Vec3(30, -200, 40);
  SolveTwoBoneIk(s, kChain, target, pose.position[2], pose);
  const double full = s.joints[2].offset.norm() + s.joints[3].offset.norm();
  EXPECT_NEAR((pose.position[3] - hip).norm(), full, 1e-9);
  EXPECT_LT(((pose.position[3] - hip).normalized() - (target - hip).normalized()).norm(), 1e-9);
  EXPECT_NEAR((pose.position[2] - hip).norm(), s.joints[2].offset.norm(), 1e-9);
}

TEST(Ik, ConsistentInputChangesNothing) {
  Skeleton s = Leg(kLafanNames);
  GlobalPose before = BentLeg(s);
  GlobalPose pose = before;
  SolveTwoBoneIk(s, kChain, before.position[3], before.position[2], pose);
  for (int j = 0; j < 5; ++j) {
    EXPECT_LT((pose.rotation[j] - before.rotation[j]).cwiseAbs().maxCoeff(), 1e-9) << j;
    EXPECT_LT((pose.position[j] - before.position[j]).norm(), 1e-9) << j;
  }
}

TEST(IkChains, FoundByNamingConventions) {
  for (const auto& names : std::vector<std::vector<std::string>>{
           kLafanNames,
           {"Hips", "UpperLeg_L", "LowerLeg_L", "Foot_L", "Toes_L"},
           {"mixamorig:Hips", "mixamorig:LeftUpLeg", "mixamorig:LeftLeg", "mixamorig:LeftFoot",
            "mixamorig:LeftToeBase"},
           {"root", "lfemur", "ltibia", "lfoot", "ltoes"}}) {
    Skeleton s = Leg(names);
    std::vector<IkChain> chains = FindIkChains(s, IkMode::kLegs);
    ASSERT_EQ(chains.size(), 1u) << names[1];
    EXPECT_EQ(chains[0].root, 1);
    EXPECT_EQ(chains[0].mid, 2);
    EXPECT_EQ(chains[0].end, 3);
    EXPECT_TRUE(FindIkChains(s, IkMode::kNone).empty());
  }
  // Arms only with "limbs".
  Skeleton arm = Leg({"Spine", "LeftArm", "LeftForeArm", "LeftHand", "LeftHandEnd"});
  EXPECT_TRUE(FindIkChains(arm, IkMode::kLegs).empty());
  EXPECT_EQ(FindIkChains(arm, IkMode::kLimbs).size(), 1u);
}

TEST(IkChains, ExplicitChainsAndErrors) {
  Skeleton s = Leg(kLafanNames);
  std::vector<IkChain> chains =
      ParseIkChains(s, "LeftUpLeg, LeftLeg, LeftFoot;LeftLeg,LeftFoot,LeftToe");
  ASSERT_EQ(chains.size(), 2u);
  EXPECT_EQ(chains[1].root, 2);
  EXPECT_EQ(chains[1].end, 4);
  EXPECT_THROW(ParseIkChains(s, "LeftUpLeg,LeftLeg,Nope"), Error);
  EXPECT_THROW(ParseIkChains(s, "LeftUpLeg,LeftFoot,LeftToe"), Error);  // not parent -> child
  EXPECT_THROW(ParseIkChains(s, "LeftUpLeg,LeftLeg"), Error);
  EXPECT_THROW(ParseIkChains(s, ""), Error);
  EXPECT_EQ(ParseIkMode("limbs"), IkMode::kLimbs);
  EXPECT_THROW(ParseIkMode("arms"), Error);
}

// Straight legs (section below): a biped whose thigh and shin offsets are collinear, so that a
// zero knee rotation is full extension.
constexpr double kDegree = 3.14159265358979323846 / 180.0;
const Vec3 kFarRoot(812.0, 92.835, -655.0);

Skeleton StraightLegs() {
  Skeleton s;
  s.joints.push_back(MakeJoint("Hips", -1, Vec3::Zero()));
  s.joints.back().channels.insert(s.joints.back().channels.begin(),
                                  {Channel{false, 0}, Channel{false, 1}, Channel{false, 2}});
  for (double side : {1.0, -1.0}) {
    const int hip = s.joint_count();
    s.joints.push_back(
        MakeJoint(side > 0 ? "LeftUpLeg" : "RightUpLeg", 0, Vec3(side * 8.413, -6.127, 1.539)));
    s.joints.push_back(MakeJoint(side > 0 ? "LeftLeg" : "RightLeg", hip, Vec3(0, -42.137, 0)));
    s.joints.push_back(
        MakeJoint(side > 0 ? "LeftFoot" : "RightFoot", hip + 1, Vec3(0, -41.071, 0)));
  }
  s.joints.push_back(MakeJoint("Spine", 0, Vec3(0, 10, 0)));
  s.joints.push_back(MakeJoint("Head", 7, Vec3(0, 50, 0)));
  return s;
}

// Local rotations of StraightLegs: root turned `yaw` about Y, each hip flexed by `hip` (the
// right one the other way), each knee bent by `knee` (0: straight).
LocalPose StraightLegsPose(const Skeleton& s, double yaw, double hip, double knee) {
  LocalPose local;
  local.rotation.assign(s.joint_count(), Mat3::Identity());
  for (const Joint& j : s.joints) local.translation.push_back(j.offset);
  local.translation[0] = kFarRoot;
  local.rotation[0] = AxisRotation(1, yaw) * AxisRotation(0, 3 * kDegree);
  local.rotation[1] = AxisRotation(0, -hip) * AxisRotation(2, 3 * kDegree);
  local.rotation[4] = AxisRotation(0, hip) * AxisRotation(2, -3 * kDegree);
  local.rotation[2] = local.rotation[5] = AxisRotation(0, knee);
  return local;
}

const IkChain kLeftLeg{1, 2, 3};
constexpr double kTolerance = 1e-4;  // what IkTolerance gives for these legs, about

double MaxJointMove(const GlobalPose& a, const GlobalPose& b) {
  double worst = 0;
  for (size_t j = 0; j < a.position.size(); ++j) {
    worst = std::max(worst, (a.position[j] - b.position[j]).norm());
  }
  return worst;
}

// Straight (180° between thigh and shin) and nearly straight (179.9°) legs.
const double kKnees[] = {0.0, 0.1 * kDegree};

TEST(IkStraight, NoiseWithinTheToleranceLeavesTheLegAsFk) {
  const Skeleton s = StraightLegs();
  for (double knee : kKnees) {
    const GlobalPose before = ForwardKinematics(s, StraightLegsPose(s, 0.5, 0.4, knee));
    const Vec3 hip = before.position[1];
    const Vec3 foot = before.position[3];
    const Vec3 along = (foot - hip).normalized();
    // Target nearer the hip (the case that would bend the knee), further, and sideways.
    for (const Vec3& noise : {Vec3(-0.9 * kTolerance * along), Vec3(0.9 * kTolerance * along),
                              Vec3(0.5 * kTolerance * along.unitOrthogonal())}) {
      GlobalPose pose = before;
      SolveTwoBoneIk(s, kLeftLeg, foot + noise, before.position[2] + noise, pose, kTolerance);
      EXPECT_EQ(MaxJointMove(pose, before), 0.0) << knee;
      for (int j = 0; j < s.joint_count(); ++j) EXPECT_EQ(pose.rotation[j], before.rotation[j]);
    }
    // The exact solve (tolerance 0) bends or turns the knee by far more than the noise: the
    // singular case the tolerance is for.
    GlobalPose exact = before;
    SolveTwoBoneIk(s, kLeftLeg, foot - 0.9 * kTolerance * along, before.position[2], exact, 0.0);
    EXPECT_GT((exact.position[2] - before.position[2]).norm(), 1e-2) << knee;
    std::printf(
        "[ straight ] knee %.1f deg: noise 9e-05 cm towards the hip moves the exact "
        "solve's knee %.3g cm, the toleranced one 0\n",
        180.0 - knee / kDegree, (exact.position[2] - before.position[2]).norm());
  }
}

TEST(IkStraight, PerturbedReachableTargetsAreMetWithinTheTolerance) {
  const Skeleton s = StraightLegs();
  for (double knee : {0.0, 0.1 * kDegree, 40 * kDegree}) {
    const GlobalPose before = ForwardKinematics(s, StraightLegsPose(s, -0.2, 0.3, knee));
    const Vec3 hip = before.position[1];
    const Vec3 foot = before.position[3];
    const Vec3 along = (foot - hip).normalized();
    const Vec3 side = along.unitOrthogonal();
    // Where the knee points (its offset from the hip-foot line); any perpendicular if straight.
    const Vec3 knee_off =
        (before.position[2] - hip) - (before.position[2] - hip).dot(along) * along;
    const Vec3 forward = knee_off.norm() > 1e-9 ? Vec3(knee_off.normalized()) : along.cross(side);
    int reachable = 0;
    for (const Vec3& move : {Vec3(-1.5 * kTolerance * along), Vec3(-3 * kTolerance * along),
                             Vec3(-0.01 * along), Vec3(-5 * along + 0.5 * forward),
                             Vec3(0.01 * side), Vec3(1.0 * side - 0.2 * along), Vec3(3, 2, -4)}) {
      const Vec3 target = foot + move;
      if ((target - hip).norm() > 42.137 + 41.071) continue;  // out of reach: the next test
      ++reachable;
      GlobalPose pose = before;
      // The pole: the knee moved with the target, a little forward (where an animator's knee
      // points); on the line for the straight leg, the bend comes from the current knee.
      SolveTwoBoneIk(s, kLeftLeg, target, before.position[2] + 0.5 * move + 0.3 * forward, pose,
                     kTolerance);
      const double miss = (pose.position[3] - target).norm();
      EXPECT_LE(miss, kTolerance + 1e-12) << knee << " " << move.transpose();
      if (std::abs((foot - hip).norm() - (target - hip).norm()) >= 2 * kTolerance) {
        EXPECT_LT(miss, 1e-10) << knee << " " << move.transpose();
      }
      EXPECT_EQ(pose.position[1], hip);
      EXPECT_NEAR((pose.position[2] - hip).norm(), 42.137, 1e-10);
      EXPECT_NEAR((pose.position[3] - pose.position[2]).norm(), 41.071, 1e-10);
      EXPECT_LT((pose.rotation[3] - before.rotation[3]).norm(), 1e-12);
    }
    EXPECT_GE(reachable, 5) << knee;
  }
}

TEST(IkStraight, TargetSlightlyOutOfReachStretchesTheLegTowardsIt) {
  const Skeleton s = StraightLegs();
  const GlobalPose before = ForwardKinematics(s, StraightLegsPose(s, 0.5, 0.4, 0.0));
  const Vec3 hip = before.position[1];
  const double full = 42.137 + 41.071;
  const Vec3 along = (before.position[3] - hip).normalized();
  const Vec3 side = along.unitOrthogonal();
  // 0.01 cm beyond reach, 0.5 degree off the leg's direction: straight, pointing at it.
  const Vec3 direction = (along + std::tan(0.5 * kDegree) * side).normalized();
  const Vec3 target = hip + (full + 0.01) * direction;
  GlobalPose pose = before;
  SolveTwoBoneIk(s, kLeftLeg, target, before.position[2], pose, kTolerance);
  EXPECT_NEAR((pose.position[3] - hip).norm(), full, 1e-10);
  EXPECT_LT(((pose.position[3] - hip).normalized() - direction).norm(), 1e-12);
  EXPECT_NEAR((pose.position[2] - hip).norm(), 42.137, 1e-10);
  EXPECT_LT((pose.position[2] - hip).cross(direction).norm(), 1e-9);  // the knee on the line
  EXPECT_NEAR((pose.position[3] - target).norm(), 0.01, 1e-10);
  // Out of reach along the leg by less than the tolerance: nothing moves.
  pose = before;
  SolveTwoBoneIk(s, kLeftLeg, hip + (full + 0.5 * kTolerance) * along, before.position[2], pose,
                 kTolerance);
  EXPECT_EQ(MaxJointMove(pose, before), 0.0);
}

TEST(IkStraight, ToleranceIsEightUlpsOfTheStoredMagnitudes) {
  const Skeleton s = StraightLegs();
  const LocalPose local = StraightLegsPose(s, 0.5, 0.4, 0.0);
  const GlobalPose pose = ForwardKinematics(s, local);
  std::vector<double> positions(3 * s.joint_count(), 0.0);
  const Vec3 root(1.5, 92.835, -2.0), foot(9.0, 10.0, 20.0);
  for (int k = 0; k < 3; ++k) {
    positions[k] = root[k];
    positions[9 + k] = foot[k];
  }
  const double bones = s.joints[1].offset.norm() + 42.137 + 41.071;
  EXPECT_NEAR(IkTolerance(s, kLeftLeg, pose, positions.data(), kFloat32Precision),
              8.0 * std::ldexp(1.0, -24) * (root.norm() + foot.norm() + bones), 1e-15);
  EXPECT_EQ(IkTolerance(s, kLeftLeg, pose, positions.data(), 0.0), 0.0);
  // With position channels on every joint down to the foot (as in Bandai Namco), the foot of
  // the consistent pose is the predicted one: only the foot's own rounding is left, twice.
  Skeleton six = s;
  for (int j = 1; j <= 3; ++j) {
    six.joints[j].channels.insert(six.joints[j].channels.begin(),
                                  {Channel{false, 0}, Channel{false, 1}, Channel{false, 2}});
  }
  EXPECT_NEAR(IkTolerance(six, kLeftLeg, pose, positions.data(), kFloat32Precision),
              8.0 * std::ldexp(1.0, -24) * 2 * foot.norm(), 1e-15);
  // Down to the hip only: the anchor is the hip, the bones below it count.
  six.joints[2].channels.erase(six.joints[2].channels.begin(), six.joints[2].channels.begin() + 3);
  positions[3 + 0] = 8.0;  // the hip's root-space position
  EXPECT_NEAR(IkTolerance(six, kLeftLeg, pose, positions.data(), kFloat32Precision),
              8.0 * std::ldexp(1.0, -24) * (8.0 + foot.norm() + 42.137 + 41.071), 1e-15);
}

// A motion of StraightLegs frames: the T-pose, straight legs swinging, knees at 179.9°, bent.
Motion StraightLegMotion() {
  Motion m;
  m.skeleton = StraightLegs();
  m.frame_time = 1.0 / 120.0;
  const int channels = m.skeleton.channel_count();
  const double frames[][3] = {{0, 0, 0},       {0.5, 0.4, 0},   {-2.0, -0.3, 0},
                              {0.5, 0.4, 0.1}, {1.2, 0.1, 0.1}, {0.3, 0.6, 35}};
  for (const auto& f : frames) {
    const LocalPose local = StraightLegsPose(m.skeleton, f[0], f[1] * 1.0, f[2] * kDegree);
    std::vector<double> line(channels, 0.0);
    for (int k = 0; k < 3; ++k) line[k] = kFarRoot[k];
    const std::vector<int> offsets = m.skeleton.channel_offsets();
    for (int j = 0; j < m.skeleton.joint_count(); ++j) {
      double angles[3];
      MatrixToEuler(local.rotation[j], m.skeleton.rotation_order(j), angles, nullptr);
      for (int k = 0; k < 3; ++k) line[offsets[j] + (j == 0 ? 3 : 0) + k] = angles[k];
    }
    m.values.insert(m.values.end(), line.begin(), line.end());
    ++m.frame_count;
  }
  return m;
}

TEST(IkStraight, Float32StreamRoundTripWithDefaultIkIsWithinAThousandthOfACm) {
  const Motion original = StraightLegMotion();
  FeatureClip clip;
  clip.header.skeleton = original.skeleton;
  clip.header.frame_time = original.frame_time;
  clip.header.rig = DetectFeatureRig(original);
  clip.poses = PosesOf(original, clip.header.rig);
  const FeatureClip stored = ParseFeatureStream(FormatFeatureStream(clip), "straight.feat");
  double worst[2] = {0, 0};
  for (int exact = 0; exact < 2; ++exact) {
    ReconstructOptions options;
    options.ik_chains = FindIkChains(original.skeleton, IkMode::kLegs);
    ASSERT_EQ(options.ik_chains.size(), 2u);
    if (exact) options.value_precision = 0.0;
    const Motion back =
        MotionOfPoses(stored.poses, original.skeleton, original.frame_time, options);
    for (int f = 0; f < original.frame_count; ++f) {
      worst[exact] =
          std::max(worst[exact], MaxJointMove(GlobalPoseOf(original, f), GlobalPoseOf(back, f)));
    }
  }
  std::printf(
      "[ straight ] float32 round trip, %d frames: worst joint error %.3g cm with the "
      "default IK, %.3g cm with exact IK\n",
      original.frame_count, worst[0], worst[1]);
  EXPECT_LT(worst[0], 1e-4);
  EXPECT_GT(worst[1], 1e-3);  // the frames do exercise the singular case
}

}  // namespace
}  // namespace silk
