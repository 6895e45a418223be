// Joint maps (dataio/joint_map.h) of the shared clips: each naming convention with a real file
// maps every slot to the right joint by name, and every clip of the shared folders, its joints
// renamed J0, J1, ..., gets the same map from the hierarchy and the geometry of its frame 0.

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <string>
#include <vector>

#include "dataio/bvh.h"
#include "dataio/joint_map.h"
#include "tests/joint_map_test_util.h"

namespace silk {
namespace {

namespace fs = std::filesystem;

const std::string kData = SILK_SHARED_DATA;

using test::Describe;
using test::UnmappedNames;

Motion Renamed(Motion m) {
  for (int j = 0; j < m.skeleton.joint_count(); ++j)
    m.skeleton.joints[j].name = "J" + std::to_string(j);
  return m;
}

struct Expected {
  const char* file;
  const char* found_by;
  const char* map;
  const char* unmapped;  // nullptr: not compared (Character Creator's 77)
  int unmapped_count;
};

const Expected kExpected[] = {
    {"lafan1/dance1_subject1.bvh", "names (LaFAN1)",
     "pelvis=Hips spine1=Spine spine2=Spine1 spine3=Spine2 neck1=Neck head=Head "
     "clavicle_l=LeftShoulder upper_arm_l=LeftArm forearm_l=LeftForeArm hand_l=LeftHand "
     "clavicle_r=RightShoulder upper_arm_r=RightArm forearm_r=RightForeArm hand_r=RightHand "
     "thigh_l=LeftUpLeg shin_l=LeftLeg foot_l=LeftFoot toe_l=LeftToe thigh_r=RightUpLeg "
     "shin_r=RightLeg foot_r=RightFoot toe_r=RightToe",
     "", 0},
    {"bandai-namco-1/dataset-1_bow_active_001.bvh", "names (Bandai Namco)",
     "pelvis=Hips spine1=Spine spine2=Chest neck1=Neck head=Head clavicle_l=Shoulder_L "
     "upper_arm_l=UpperArm_L forearm_l=LowerArm_L hand_l=Hand_L clavicle_r=Shoulder_R "
     "upper_arm_r=UpperArm_R forearm_r=LowerArm_R hand_r=Hand_R thigh_l=UpperLeg_L "
     "shin_l=LowerLeg_L foot_l=Foot_L toe_l=Toes_L thigh_r=UpperLeg_R shin_r=LowerLeg_R "
     "foot_r=Foot_R toe_r=Toes_R",
     "joint_Root", 1},
    {"other-rigs/character-creator_60fps_cmu-007_12.bvh", "names (Character Creator)",
     "pelvis=CC_Base_Hip spine1=CC_Base_Waist spine2=CC_Base_Spine01 spine3=CC_Base_Spine02 "
     "neck1=CC_Base_NeckTwist01 neck2=CC_Base_NeckTwist02 head=CC_Base_Head "
     "clavicle_l=CC_Base_L_Clavicle upper_arm_l=CC_Base_L_Upperarm "
     "forearm_l=CC_Base_L_Forearm hand_l=CC_Base_L_Hand clavicle_r=CC_Base_R_Clavicle "
     "upper_arm_r=CC_Base_R_Upperarm forearm_r=CC_Base_R_Forearm hand_r=CC_Base_R_Hand "
     "thigh_l=CC_Base_L_Thigh shin_l=CC_Base_L_Calf foot_l=CC_Base_L_Foot "
     "toe_l=CC_Base_L_ToeBase thigh_r=CC_Base_R_Thigh shin_r=CC_Base_R_Calf "
     "foot_r=CC_Base_R_Foot toe_r=CC_Base_R_ToeBase",
     nullptr, 77},
    {"other-rigs/blender-metarig_24fps_reactidle-003_genuine.bvh", "names (Blender metarig)",
     "pelvis=pelvis spine1=spine spine2=spine.001 neck1=neck head=face clavicle_l=shoulder.L "
     "upper_arm_l=upper_arm.L forearm_l=forearm.L clavicle_r=shoulder.R "
     "upper_arm_r=upper_arm.R forearm_r=forearm.R thigh_l=thigh.L shin_l=shin.L "
     "foot_l=foot.L thigh_r=thigh.R shin_r=shin.R foot_r=foot.R",
     "pelvis.L pelvis.R", 2},
    {"other-rigs/cmu-asf-names_120fps_walk_speed_variation.bvh", "names (CMU ASF)",
     "pelvis=pelvis spine1=thorax head=head clavicle_l=lclavicle upper_arm_l=lhumerus "
     "forearm_l=lradius hand_l=lhand clavicle_r=rclavicle upper_arm_r=rhumerus "
     "forearm_r=rradius hand_r=rhand thigh_l=lfemur shin_l=ltibia foot_l=lfoot toe_l=ltoes "
     "thigh_r=rfemur shin_r=rtibia foot_r=rfoot toe_r=rtoes",
     "root", 1},
    {"other-rigs/hips-spine3_120fps_jumping.bvh", "names (MotionBuilder)",
     "pelvis=Hips spine1=Spine spine2=Spine1 spine3=Spine2 spine4=Spine3 neck1=Neck head=Head "
     "clavicle_l=LeftShoulder upper_arm_l=LeftArm forearm_l=LeftForeArm hand_l=LeftHand "
     "clavicle_r=RightShoulder upper_arm_r=RightArm forearm_r=RightForeArm hand_r=RightHand "
     "thigh_l=LeftUpLeg shin_l=LeftLeg foot_l=LeftFoot toe_l=LeftToeBase thigh_r=RightUpLeg "
     "shin_r=RightLeg foot_r=RightFoot toe_r=RightToeBase",
     "RightHandEnd RightHandThumb1 LeftHandEnd LeftHandThumb1", 4},
    {"other-rigs/cmu-cgspeed_30fps_jumping_jacks.bvh", "names (CMU cgspeed)",
     "pelvis=Hips spine1=lowerback spine2=Chest spine3=Chest2 neck1=lowerneck neck2=Neck "
     "head=Head clavicle_l=LeftCollar upper_arm_l=LeftShoulder forearm_l=LeftElbow "
     "hand_l=LeftWrist clavicle_r=RightCollar upper_arm_r=RightShoulder "
     "forearm_r=RightElbow hand_r=RightWrist thigh_l=LeftHip shin_l=LeftKnee "
     "foot_l=LeftAnkle toe_l=LeftToe thigh_r=RightHip shin_r=RightKnee foot_r=RightAnkle "
     "toe_r=RightToe",
     "LHipJoint RHipJoint lhand LFingers LThumb rhand RFingers RThumb", 8},
};

TEST(DataJointMap, EachConventionMapsByName) {
  for (const Expected& e : kExpected) {
    SCOPED_TRACE(e.file);
    const Motion motion = ReadBvhFile(kData + "/" + e.file);
    const JointMap map = FindJointMap(motion);
    EXPECT_EQ(map.found_by, e.found_by);
    EXPECT_EQ(Describe(map, motion.skeleton), e.map);
    EXPECT_EQ(static_cast<int>(map.unmapped(motion.skeleton).size()), e.unmapped_count);
    if (e.unmapped != nullptr) {
      EXPECT_EQ(UnmappedNames(map, motion.skeleton), e.unmapped);
    }
    EXPECT_NO_THROW(ValidateJointMap(map, motion.skeleton, e.file));
  }
}

// Character Creator's helpers stay unmapped: the pelvis is CC_Base_Hip (legs and spine share
// it), not CC_Base_Pelvis at the same place below it; twist and share bones, toes, fingers.
TEST(DataJointMap, CharacterCreatorHelpersStayUnmapped) {
  const Motion motion = ReadBvhFile(kData + "/other-rigs/character-creator_60fps_cmu-007_12.bvh");
  const JointMap map = FindJointMap(motion);
  const std::vector<int> unmapped = map.unmapped(motion.skeleton);
  for (const char* name : {"CC_Base_Pelvis", "CC_Base_L_ThighTwist01", "CC_Base_R_CalfTwist02",
                           "CC_Base_L_ToeBaseShareBone", "CC_Base_FacialBone",
                           "CC_Base_L_UpperarmTwist01", "CC_Base_R_Breast", "CC_Base_L_Thumb1"}) {
    const int j = motion.skeleton.find(name);
    ASSERT_GE(j, 0) << name;
    EXPECT_NE(std::find(unmapped.begin(), unmapped.end(), j), unmapped.end()) << name;
  }
}

// Every clip of the shared folders (27 LaFAN1, 174 Bandai Namco, 5 other rigs), renamed: the
// hierarchy finds the name map, slot for slot, from its first frame.
TEST(DataJointMap, HierarchyAgreesWithNamesOnEveryClip) {
  int clips = 0;
  for (const char* folder : {"lafan1", "bandai-namco-1", "other-rigs"}) {
    std::vector<fs::path> files;
    for (const auto& entry : fs::directory_iterator(kData + "/" + folder))
      if (entry.path().extension() == ".bvh") files.push_back(entry.path());
    std::sort(files.begin(), files.end());
    ASSERT_FALSE(files.empty()) << folder;
    for (const fs::path& file : files) {
      SCOPED_TRACE(file.string());
      const Motion motion = ReadBvhFile(file.string());
      const JointMap by_names = FindJointMap(motion);
      ASSERT_EQ(by_names.found_by.rfind("names (", 0), 0u);
      const JointMap by_hierarchy = FindJointMap(Renamed(motion));
      EXPECT_EQ(by_hierarchy.found_by.rfind("hierarchy", 0), 0u) << by_hierarchy.found_by;
      EXPECT_EQ(Describe(by_hierarchy, motion.skeleton), Describe(by_names, motion.skeleton));
      ++clips;
    }
  }
  EXPECT_EQ(clips, 27 + 174 + 5);
}

// hips-spine3_120fps_jumping.bvh is a Z-up clip (its legs run along -Z): renamed, only the
// Z-up try finds it.
TEST(DataJointMap, ZUpClipByHierarchy) {
  const Motion motion = ReadBvhFile(kData + "/other-rigs/hips-spine3_120fps_jumping.bvh");
  EXPECT_EQ(FindJointMap(Renamed(motion)).found_by, "hierarchy (Z up)");
}

}  // namespace
}  // namespace silk
