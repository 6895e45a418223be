// Left/right mirroring of root-space poses (dataio/mirror.h) on the LaFAN1 fixture
// tests/data/example.bvh (walk4_subject1, 300 frames) and hand-edited copies of its skeleton.

#include <gtest/gtest.h>

#include <algorithm>
#include <string>
#include <vector>

#include "dataio/bvh.h"
#include "dataio/features.h"
#include "dataio/fk.h"
#include "dataio/mirror.h"
#include "lib/util/error.h"

namespace silk {
namespace {

const std::string kExample = std::string(SILK_SOURCE_DIR) + "/tests/data/example.bvh";

bool HasCandidate(const std::string& name, const std::string& expected) {
  const std::vector<std::string> c = MirrorNameCandidates(name);
  return std::find(c.begin(), c.end(), expected) != c.end();
}

TEST(Mirror, NameConventionsPairLeftAndRight) {
  EXPECT_TRUE(HasCandidate("LeftUpLeg", "RightUpLeg"));
  EXPECT_TRUE(HasCandidate("RightHand", "LeftHand"));
  EXPECT_TRUE(HasCandidate("mixamorig:LeftFoot", "mixamorig:RightFoot"));
  EXPECT_TRUE(HasCandidate("leftfoot", "rightfoot"));
  EXPECT_TRUE(HasCandidate("LEFT_ARM", "RIGHT_ARM"));
  EXPECT_TRUE(HasCandidate("UpperLeg_L", "UpperLeg_R"));
  EXPECT_TRUE(HasCandidate("hand.r", "hand.l"));
  EXPECT_TRUE(HasCandidate("L_Hip", "R_Hip"));
  EXPECT_TRUE(HasCandidate("LHipJoint", "RHipJoint"));
  EXPECT_TRUE(HasCandidate("lfemur", "rfemur"));
  EXPECT_TRUE(MirrorNameCandidates("Hips").empty());
  EXPECT_TRUE(MirrorNameCandidates("Spine1").empty());
}

TEST(Mirror, LafanSkeletonPairsByNameWithTheZReflection) {
  const Motion motion = ReadBvhFile(kExample);
  const Skeleton& s = motion.skeleton;
  const MirrorMap map = MirrorMapOf(s, DetectFeatureRig(motion));
  ASSERT_EQ(map.partner.size(), 22u);
  for (const auto& [a, b] :
       std::vector<std::pair<std::string, std::string>>{{"LeftUpLeg", "RightUpLeg"},
                                                        {"LeftToe", "RightToe"},
                                                        {"LeftShoulder", "RightShoulder"},
                                                        {"LeftHand", "RightHand"}}) {
    EXPECT_EQ(map.partner[s.find(a)], s.find(b)) << a;
    EXPECT_EQ(map.partner[s.find(b)], s.find(a)) << b;
  }
  for (const char* centre : {"Hips", "Spine", "Spine2", "Neck", "Head"})
    EXPECT_EQ(map.partner[s.find(centre)], s.find(centre)) << centre;
  // LeftUpLeg (0.103, 1.858, 10.549), RightUpLeg (0.103, 1.858, -10.549): Z, exactly.
  const Mat3 z = Vec3(1.0, 1.0, -1.0).asDiagonal();
  EXPECT_EQ(map.rest_reflection, z);
}

// The mirrored poses are poses of the same skeleton (every bone's offset, turned by its parent's
// mirrored frame, joins the mirrored joint positions), the world mirrored across z = 0 with the
// sides swapped, the facing turned the other way; mirroring twice gives the poses back.
TEST(Mirror, MirroredPosesArePosesOfTheSameSkeleton) {
  const Motion motion = ReadBvhFile(kExample);
  const Skeleton& s = motion.skeleton;
  const FeatureRig rig = DetectFeatureRig(motion);
  const MirrorMap map = MirrorMapOf(s, rig);
  const PoseMatrix poses = PosesOf(motion, rig);
  const int joints = s.joint_count();
  std::vector<double> once(poses.cols()), twice(poses.cols());
  double largest_bone_error = 0, largest_twice_error = 0;
  for (int f = 0; f < motion.frame_count; f += 7) {
    const double* pose = poses.row(f).data();
    MirrorPose(map, rig, pose, once.data());
    const GlobalPose g = GlobalPoseOfFeatures(pose, joints);
    const GlobalPose m = GlobalPoseOfFeatures(once.data(), joints);
    for (int j = 0; j < joints; ++j) {
      const int p = map.partner[j];
      const Vec3 expected(g.position[j].x(), g.position[j].y(), -g.position[j].z());
      EXPECT_LT((m.position[p] - expected).norm(), 1e-9) << "frame " << f << " joint " << j;
      EXPECT_NEAR(m.rotation[p].determinant(), 1.0, 1e-9);
      const int parent = s.joints[j].parent;
      if (parent < 0) continue;
      const Vec3 bone =
          m.position[j] - m.position[parent] - m.rotation[parent] * s.joints[j].offset;
      largest_bone_error = std::max(largest_bone_error, bone.norm());
    }
    // The facing: theta -> -theta.
    EXPECT_NEAR(once[2], pose[2], 1e-9);
    EXPECT_NEAR(once[3], -pose[3], 1e-9);
    MirrorPose(map, rig, once.data(), twice.data());
    for (int k = 0; k < poses.cols(); ++k)
      largest_twice_error = std::max(largest_twice_error, std::abs(twice[k] - pose[k]));
  }
  // The bones join to within the skeleton's own asymmetry (LaFAN1's offsets are mirror images
  // to a few 1e-4 cm, not exactly), and no further.
  double asymmetry = 0;
  for (int j = 0; j < joints; ++j)
    if (s.joints[j].parent >= 0)
      asymmetry = std::max(
          asymmetry,
          (map.rest_reflection * s.joints[j].offset - s.joints[map.partner[j]].offset).norm());
  EXPECT_GT(asymmetry, 0.0);
  EXPECT_LT(asymmetry, 1e-3);
  EXPECT_LE(largest_bone_error, asymmetry + 1e-9);
  EXPECT_LT(largest_twice_error, 1e-9);
}

// One line naming the joint: offsets that are not mirror images (as Bandai Namco's arms, whose
// right side's local X points the other way), parents that are not partners.
TEST(Mirror, AsymmetricSkeletonsAreRefusedWithOneLine) {
  const Motion motion = ReadBvhFile(kExample);
  const FeatureRig rig = DetectFeatureRig(motion);
  auto expect_refused = [&](const Skeleton& s, const std::string& part) {
    try {
      MirrorMapOf(s, rig);
      ADD_FAILURE() << "accepted; expected an error with: " << part;
    } catch (const Error& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("the skeleton is not left/right symmetric"), std::string::npos) << what;
      EXPECT_NE(what.find(part), std::string::npos) << what;
      EXPECT_EQ(what.find('\n'), std::string::npos) << what;
    }
  };
  Skeleton flipped = motion.skeleton;
  flipped.joints[flipped.find("RightForeArm")].offset *= -1.0;
  expect_refused(flipped, "'RightForeArm' (-33, 0, 0) is not the mirror image (33, 0, 0)");
  Skeleton longer = motion.skeleton;
  longer.joints[longer.find("LeftLeg")].offset.x() += 2.0;
  expect_refused(longer, "'LeftLeg'");
  Skeleton reparented = motion.skeleton;
  reparented.joints[reparented.find("RightHand")].parent = reparented.find("RightArm");
  expect_refused(reparented, "are not partners");
  // A centre joint off the plane.
  Skeleton off_centre = motion.skeleton;
  off_centre.joints[off_centre.find("Neck")].offset.z() = 3.0;
  expect_refused(off_centre, "'Neck'");
}

}  // namespace
}  // namespace silk
