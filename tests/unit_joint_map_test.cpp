// Joint maps (dataio/joint_map.h) on synthetic rigs of the conventions without a shared file
// (Mixamo, Unreal, SMPL, 3ds Max Biped, Rokoko), on the LaFAN1 fixture tests/data/example.bvh
// renamed J0.. (the hierarchy fallback), on rigs that are not humanoids, and map files.

#include <gtest/gtest.h>

#include <array>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include "dataio/bvh.h"
#include "dataio/joint_map.h"
#include "tests/joint_map_test_util.h"
#include "dataio/rotation.h"
#include "lib/util/error.h"

namespace silk {
namespace {

namespace fs = std::filesystem;

const std::string kExample = std::string(SILK_SOURCE_DIR) + "/tests/data/example.bvh";

// A one-frame rest-pose clip built joint by joint (the root gets 6 channels, the others 3).
class RigBuilder {
 public:
  int Add(const std::string& name, const std::string& parent, const Vec3& offset) {
    Joint joint;
    joint.name = name;
    joint.parent = parent.empty() ? -1 : motion_.skeleton.find(parent);
    EXPECT_TRUE(parent.empty() || joint.parent >= 0) << parent;
    joint.offset = offset;
    for (int axis : {2, 0, 1}) joint.channels.push_back({true, axis});
    if (joint.parent < 0) {
      for (int axis : {0, 1, 2})
        joint.channels.insert(joint.channels.begin() + axis, Channel{false, axis});
    }
    motion_.skeleton.joints.push_back(joint);
    return motion_.skeleton.joint_count() - 1;
  }
  void End(const std::string& name, const Vec3& offset) {
    motion_.skeleton.joints[motion_.skeleton.find(name)].end_site = offset;
  }
  Motion Build() const {
    Motion m = motion_;
    m.frame_count = 1;
    m.values.assign(m.skeleton.channel_count(), 0.0);
    const Joint& root = m.skeleton.joints[0];
    for (int axis = 0; axis < 3; ++axis) m.values[axis] = root.offset[axis];
    return m;
  }

 private:
  Motion motion_;
};

// The joint names of a humanoid, per side [left, right]; empty = the rig has no such joint.
struct HumanoidNames {
  std::string top_root;
  std::string pelvis;
  std::vector<std::string> spine;
  std::vector<std::string> neck;
  std::string head;
  std::string head_end;  // a leaf joint above the head (Mixamo's HeadTop_End)
  std::array<std::string, 2> clavicle, upper_arm, forearm, hand, hand_end;
  std::array<std::string, 2> upper_arm_twist;  // a leaf beside the forearm (Unreal)
  std::array<std::string, 2> thigh, shin, foot, toe;
  std::array<std::string, 2> thigh_twist;
  bool legs_on_spine1 = false;     // the thighs hang from the first spine joint (Biped)
  bool clavicles_on_neck = false;  // the clavicles hang from the neck (Biped)
};

// A T-pose, Y up, facing +Z (so the left side is +X), in centimetres. `facing` -1 turns the
// feet (only they) to -Z, for the hierarchy's left/right rule.
Motion Humanoid(const HumanoidNames& n, double facing = 1.0) {
  RigBuilder rig;
  std::string above;
  if (!n.top_root.empty()) {
    rig.Add(n.top_root, "", Vec3(0, 0, 0));
    above = n.top_root;
  }
  rig.Add(n.pelvis, above, Vec3(0, 100, 0));
  std::string parent = n.pelvis;
  for (const std::string& s : n.spine) {
    rig.Add(s, parent, Vec3(0, 10, 0));
    parent = s;
  }
  const std::string chest = parent;
  for (const std::string& s : n.neck) {
    rig.Add(s, parent, Vec3(0, 6, 0));
    parent = s;
  }
  rig.Add(n.head, parent, Vec3(0, 8, 0));
  if (!n.head_end.empty()) {
    rig.Add(n.head_end, n.head, Vec3(0, 18, 0));
    rig.End(n.head_end, Vec3(0, 0, 0));
  } else {
    rig.End(n.head, Vec3(0, 18, 0));
  }
  const std::string arm_root = n.clavicles_on_neck ? n.neck.at(0) : chest;
  const std::string leg_root = n.legs_on_spine1 ? n.spine.at(0) : n.pelvis;
  for (int side = 0; side < 2; ++side) {
    const double x = side == 0 ? 1.0 : -1.0;
    std::string p = arm_root;
    if (!n.clavicle[side].empty()) {
      rig.Add(n.clavicle[side], p, Vec3(3 * x, 4, 0));
      p = n.clavicle[side];
    }
    rig.Add(n.upper_arm[side], p, Vec3(12 * x, 0, 0));
    rig.Add(n.forearm[side], n.upper_arm[side], Vec3(28 * x, 0, 0));
    if (!n.upper_arm_twist[side].empty()) {
      rig.Add(n.upper_arm_twist[side], n.upper_arm[side], Vec3(14 * x, 0, 0));
      rig.End(n.upper_arm_twist[side], Vec3(1, 0, 0));
    }
    rig.Add(n.hand[side], n.forearm[side], Vec3(25 * x, 0, 0));
    if (!n.hand_end[side].empty()) {
      rig.Add(n.hand_end[side], n.hand[side], Vec3(8 * x, 0, 0));
      rig.End(n.hand_end[side], Vec3(2 * x, 0, 0));
    } else {
      rig.End(n.hand[side], Vec3(8 * x, 0, 0));
    }
    rig.Add(n.thigh[side], leg_root, Vec3(9 * x, n.legs_on_spine1 ? -15 : -5, 0));
    if (!n.thigh_twist[side].empty()) {
      rig.Add(n.thigh_twist[side], n.thigh[side], Vec3(0, -20, 0));
      rig.End(n.thigh_twist[side], Vec3(0, -1, 0));
    }
    rig.Add(n.shin[side], n.thigh[side], Vec3(0, -43, 1));
    rig.Add(n.foot[side], n.shin[side], Vec3(0, -42, -1));
    if (!n.toe[side].empty()) {
      rig.Add(n.toe[side], n.foot[side], Vec3(0, -6, 12 * facing));
      rig.End(n.toe[side], Vec3(0, 0, 5 * facing));
    } else {
      rig.End(n.foot[side], Vec3(0, -6, 15 * facing));
    }
  }
  return rig.Build();
}

// LaFAN1's names with `prefix` in front of each.
HumanoidNames MotionBuilderNames(const std::string& prefix, const std::string& toe) {
  HumanoidNames n;
  auto p = [&](const std::string& s) { return prefix + s; };
  n.pelvis = p("Hips");
  n.spine = {p("Spine"), p("Spine1"), p("Spine2")};
  n.neck = {p("Neck")};
  n.head = p("Head");
  for (int side = 0; side < 2; ++side) {
    const std::string s = side == 0 ? "Left" : "Right";
    n.clavicle[side] = p(s + "Shoulder");
    n.upper_arm[side] = p(s + "Arm");
    n.forearm[side] = p(s + "ForeArm");
    n.hand[side] = p(s + "Hand");
    n.thigh[side] = p(s + "UpLeg");
    n.shin[side] = p(s + "Leg");
    n.foot[side] = p(s + "Foot");
    n.toe[side] = p(s + toe);
  }
  return n;
}

using test::Describe;
using test::UnmappedNames;

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

// --- Slots and names -------------------------------------------------------------------------

TEST(JointMapSlots, NamesRoundTripAndAliases) {
  for (int s = 0; s < kSlotCount; ++s) EXPECT_EQ(ParseSlotName(SlotName(s)), s) << SlotName(s);
  EXPECT_STREQ(SlotName(kUpperArmL), "upper_arm_l");
  EXPECT_STREQ(SlotName(kToeR), "toe_r");
  EXPECT_STREQ(SlotName(kSpine6), "spine6");
  EXPECT_EQ(ParseSlotName("Spine"), kSpine1);
  EXPECT_EQ(ParseSlotName("NECK"), kNeck1);
  EXPECT_EQ(ParseSlotName("Thigh_L"), kThighL);
  EXPECT_EQ(ParseSlotName("elbow_l"), -1);
  EXPECT_EQ(ParseSlotName("spine7"), -1);
  EXPECT_STREQ(SlotName(kSlotCount), "?");
}

TEST(JointMapSlots, RequiredSlots) {
  int required = 0;
  for (int s = 0; s < kSlotCount; ++s) required += IsRequiredSlot(s) ? 1 : 0;
  EXPECT_EQ(required, 12);  // pelvis, head, 2 x (upper arm, forearm, thigh, shin, foot)
  EXPECT_TRUE(IsRequiredSlot(kPelvis));
  EXPECT_TRUE(IsRequiredSlot(kForearmR));
  EXPECT_TRUE(IsRequiredSlot(kFootL));
  EXPECT_FALSE(IsRequiredSlot(kHandL));
  EXPECT_FALSE(IsRequiredSlot(kToeR));
  EXPECT_FALSE(IsRequiredSlot(kClavicleL));
  EXPECT_FALSE(IsRequiredSlot(kSpine1));
  EXPECT_FALSE(IsRequiredSlot(kNeck1));
}

TEST(JointMapNames, SideAndBase) {
  struct Case {
    const char* name;
    JointSide side;
    const char* base;
  };
  const Case cases[] = {
      {"LeftUpLeg", kLeftSide, "upleg"},
      {"RightHandThumb1", kRightSide, "handthumb1"},
      {"mixamorig:LeftFoot", kLeftSide, "foot"},
      {"UpperLeg_L", kLeftSide, "upperleg"},
      {"thigh.L", kLeftSide, "thigh"},
      {"upper_arm.R", kRightSide, "upperarm"},
      {"calf_l", kLeftSide, "calf"},
      {"L_Hip", kLeftSide, "hip"},
      {"CC_Base_R_Thigh", kRightSide, "ccbasethigh"},
      {"Bip01 L Toe0", kLeftSide, "toe0"},
      {"Bip01 Pelvis", kNoSide, "pelvis"},
      {"ValveBiped.Bip01_R_Hand", kRightSide, "hand"},
      {"lfemur", kLeftSide, "femur"},
      {"rhumerus", kRightSide, "humerus"},
      {"LHipJoint", kLeftSide, "hipjoint"},
      {"lhand", kLeftSide, "hand"},
      {"lowerback", kNoSide, "lowerback"},
      {"root", kNoSide, "root"},
      {"spine.001", kNoSide, "spine001"},
      {"spine_03", kNoSide, "spine03"},
      {"HandLeft", kLeftSide, "hand"},
      {"Hips", kNoSide, "hips"},
  };
  for (const Case& c : cases) {
    const NameParts parts = SplitJointName(c.name);
    EXPECT_EQ(parts.side, c.side) << c.name;
    EXPECT_EQ(parts.base, c.base) << c.name;
  }
  EXPECT_EQ(SplitJointName("mixamorig:Hips").name_space, "mixamorig");
  EXPECT_EQ(SplitJointName("Hips").name_space, "");
}

// --- Conventions without a shared file -------------------------------------------------------

TEST(JointMapConventions, MixamoWithAnyPrefix) {
  for (const std::string prefix : {"mixamorig:", "Character1:"}) {
    HumanoidNames n = MotionBuilderNames(prefix, "ToeBase");
    n.head_end = prefix + "HeadTop_End";
    n.hand_end = {prefix + "LeftHandIndex1", prefix + "RightHandIndex1"};
    const Motion m = Humanoid(n);
    const JointMap map = FindJointMap(m);
    EXPECT_EQ(map.found_by, "names (Mixamo)");
    const std::string p = prefix;
    EXPECT_EQ(Describe(map, m.skeleton),
              "pelvis=" + p + "Hips spine1=" + p + "Spine spine2=" + p + "Spine1 spine3=" + p +
                  "Spine2 neck1=" + p + "Neck head=" + p + "Head clavicle_l=" + p +
                  "LeftShoulder upper_arm_l=" + p + "LeftArm forearm_l=" + p +
                  "LeftForeArm hand_l=" + p + "LeftHand clavicle_r=" + p +
                  "RightShoulder upper_arm_r=" + p + "RightArm forearm_r=" + p +
                  "RightForeArm hand_r=" + p + "RightHand thigh_l=" + p + "LeftUpLeg shin_l=" + p +
                  "LeftLeg foot_l=" + p + "LeftFoot toe_l=" + p + "LeftToeBase thigh_r=" + p +
                  "RightUpLeg shin_r=" + p + "RightLeg foot_r=" + p + "RightFoot toe_r=" + p +
                  "RightToeBase");
    EXPECT_EQ(UnmappedNames(map, m.skeleton),
              p + "HeadTop_End " + p + "LeftHandIndex1 " + p + "RightHandIndex1");
  }
}

TEST(JointMapConventions, UnrealMannequin) {
  HumanoidNames n;
  n.top_root = "root";
  n.pelvis = "pelvis";
  n.spine = {"spine_01", "spine_02", "spine_03", "spine_04", "spine_05"};
  n.neck = {"neck_01", "neck_02"};
  n.head = "head";
  for (int side = 0; side < 2; ++side) {
    const std::string s = side == 0 ? "_l" : "_r";
    n.clavicle[side] = "clavicle" + s;
    n.upper_arm[side] = "upperarm" + s;
    n.upper_arm_twist[side] = "upperarm_twist_01" + s;
    n.forearm[side] = "lowerarm" + s;
    n.hand[side] = "hand" + s;
    n.thigh[side] = "thigh" + s;
    n.thigh_twist[side] = "thigh_twist_01" + s;
    n.shin[side] = "calf" + s;
    n.foot[side] = "foot" + s;
    n.toe[side] = "ball" + s;
  }
  const Motion m = Humanoid(n);
  const JointMap map = FindJointMap(m);
  EXPECT_EQ(map.found_by, "names (Unreal mannequin)");
  EXPECT_EQ(Describe(map, m.skeleton),
            "pelvis=pelvis spine1=spine_01 spine2=spine_02 spine3=spine_03 spine4=spine_04 "
            "spine5=spine_05 neck1=neck_01 neck2=neck_02 head=head clavicle_l=clavicle_l "
            "upper_arm_l=upperarm_l forearm_l=lowerarm_l hand_l=hand_l clavicle_r=clavicle_r "
            "upper_arm_r=upperarm_r forearm_r=lowerarm_r hand_r=hand_r thigh_l=thigh_l "
            "shin_l=calf_l foot_l=foot_l toe_l=ball_l thigh_r=thigh_r shin_r=calf_r "
            "foot_r=foot_r toe_r=ball_r");
  EXPECT_EQ(UnmappedNames(map, m.skeleton),
            "root upperarm_twist_01_l thigh_twist_01_l upperarm_twist_01_r thigh_twist_01_r");
  EXPECT_EQ(map.spine_count(), 5);
  EXPECT_EQ(map.neck_count(), 2);
  EXPECT_EQ(map.slot_found_by[kThighL], "name");
  EXPECT_EQ(map.slot_found_by[kSpine3], "chain");
}

TEST(JointMapConventions, Smpl) {
  HumanoidNames n;
  n.pelvis = "Pelvis";
  n.spine = {"Spine1", "Spine2", "Spine3"};
  n.neck = {"Neck"};
  n.head = "Head";
  for (int side = 0; side < 2; ++side) {
    const std::string s = side == 0 ? "L_" : "R_";
    n.clavicle[side] = s + "Collar";
    n.upper_arm[side] = s + "Shoulder";
    n.forearm[side] = s + "Elbow";
    n.hand[side] = s + "Wrist";
    n.hand_end[side] = s + "Hand";
    n.thigh[side] = s + "Hip";
    n.shin[side] = s + "Knee";
    n.foot[side] = s + "Ankle";
    n.toe[side] = s + "Foot";
  }
  const Motion m = Humanoid(n);
  const JointMap map = FindJointMap(m);
  EXPECT_EQ(map.found_by, "names (SMPL)");
  EXPECT_EQ(Describe(map, m.skeleton),
            "pelvis=Pelvis spine1=Spine1 spine2=Spine2 spine3=Spine3 neck1=Neck head=Head "
            "clavicle_l=L_Collar upper_arm_l=L_Shoulder forearm_l=L_Elbow hand_l=L_Wrist "
            "clavicle_r=R_Collar upper_arm_r=R_Shoulder forearm_r=R_Elbow hand_r=R_Wrist "
            "thigh_l=L_Hip shin_l=L_Knee foot_l=L_Ankle toe_l=L_Foot thigh_r=R_Hip "
            "shin_r=R_Knee foot_r=R_Ankle toe_r=R_Foot");
  EXPECT_EQ(UnmappedNames(map, m.skeleton), "L_Hand R_Hand");
}

// 3ds Max's Biped: the thighs hang from "Bip01 Spine" and the clavicles from "Bip01 Neck", so
// the neck is the chest (the top spine joint) and the rig has no neck slot.
TEST(JointMapConventions, Biped) {
  HumanoidNames n;
  n.top_root = "Bip01";
  n.pelvis = "Bip01 Pelvis";
  n.spine = {"Bip01 Spine", "Bip01 Spine1", "Bip01 Spine2"};
  n.neck = {"Bip01 Neck"};
  n.head = "Bip01 Head";
  n.legs_on_spine1 = true;
  n.clavicles_on_neck = true;
  for (int side = 0; side < 2; ++side) {
    const std::string s = side == 0 ? "Bip01 L " : "Bip01 R ";
    n.clavicle[side] = s + "Clavicle";
    n.upper_arm[side] = s + "UpperArm";
    n.forearm[side] = s + "Forearm";
    n.hand[side] = s + "Hand";
    n.thigh[side] = s + "Thigh";
    n.shin[side] = s + "Calf";
    n.foot[side] = s + "Foot";
    n.toe[side] = s + "Toe0";
  }
  const Motion m = Humanoid(n);
  const JointMap map = FindJointMap(m);
  EXPECT_EQ(map.found_by, "names (3ds Max Biped)");
  EXPECT_EQ(Describe(map, m.skeleton),
            "pelvis=Bip01 Pelvis spine1=Bip01 Spine spine2=Bip01 Spine1 spine3=Bip01 Spine2 "
            "spine4=Bip01 Neck head=Bip01 Head clavicle_l=Bip01 L Clavicle "
            "upper_arm_l=Bip01 L UpperArm forearm_l=Bip01 L Forearm hand_l=Bip01 L Hand "
            "clavicle_r=Bip01 R Clavicle upper_arm_r=Bip01 R UpperArm "
            "forearm_r=Bip01 R Forearm hand_r=Bip01 R Hand thigh_l=Bip01 L Thigh "
            "shin_l=Bip01 L Calf foot_l=Bip01 L Foot toe_l=Bip01 L Toe0 "
            "thigh_r=Bip01 R Thigh shin_r=Bip01 R Calf foot_r=Bip01 R Foot "
            "toe_r=Bip01 R Toe0");
  EXPECT_EQ(UnmappedNames(map, m.skeleton), "Bip01");
  EXPECT_EQ(map.neck_count(), 0);
}

TEST(JointMapConventions, Rokoko) {
  HumanoidNames n;
  n.pelvis = "Hips";
  n.spine = {"Spine1", "Spine2", "Spine3", "Spine4"};
  n.neck = {"Neck"};
  n.head = "Head";
  for (int side = 0; side < 2; ++side) {
    const std::string s = side == 0 ? "Left" : "Right";
    n.clavicle[side] = s + "Shoulder";
    n.upper_arm[side] = s + "Arm";
    n.forearm[side] = s + "ForeArm";
    n.hand[side] = s + "Hand";
    n.thigh[side] = s + "Thigh";
    n.shin[side] = s + "Shin";
    n.foot[side] = s + "Foot";
    n.toe[side] = s + "Toe";
  }
  const Motion m = Humanoid(n);
  const JointMap map = FindJointMap(m);
  EXPECT_EQ(map.found_by, "names (Rokoko)");
  EXPECT_EQ(Describe(map, m.skeleton),
            "pelvis=Hips spine1=Spine1 spine2=Spine2 spine3=Spine3 spine4=Spine4 neck1=Neck "
            "head=Head clavicle_l=LeftShoulder upper_arm_l=LeftArm forearm_l=LeftForeArm "
            "hand_l=LeftHand clavicle_r=RightShoulder upper_arm_r=RightArm "
            "forearm_r=RightForeArm hand_r=RightHand thigh_l=LeftThigh shin_l=LeftShin "
            "foot_l=LeftFoot toe_l=LeftToe thigh_r=RightThigh shin_r=RightShin "
            "foot_r=RightFoot toe_r=RightToe");
  EXPECT_EQ(UnmappedNames(map, m.skeleton), "");
}

// More spine (neck) joints than slots: the first five (two) and the top one are mapped.
TEST(JointMapChains, LongChainsKeepTheirFirstAndTopJoints) {
  HumanoidNames n = MotionBuilderNames("", "Toe");
  n.spine = {"Spine", "Spine1", "Spine2", "Spine3", "Spine4", "Spine5", "Spine6", "Spine7"};
  n.neck = {"Neck", "Neck1", "Neck2", "Neck3"};
  const Motion m = Humanoid(n);
  const JointMap map = FindJointMap(m);
  EXPECT_EQ(map.spine_count(), kMaxSpineSlots);
  EXPECT_EQ(map.neck_count(), kMaxNeckSlots);
  const Skeleton& s = m.skeleton;
  EXPECT_EQ(map.joint[kSpine1], s.find("Spine"));
  EXPECT_EQ(map.joint[kSpine5], s.find("Spine4"));
  EXPECT_EQ(map.joint[kSpine6], s.find("Spine7"));
  EXPECT_EQ(map.joint[kNeck2], s.find("Neck1"));
  EXPECT_EQ(map.joint[kNeck3], s.find("Neck3"));
  EXPECT_EQ(UnmappedNames(map, s), "Spine5 Spine6 Neck2");
}

// --- The hierarchy -----------------------------------------------------------------------------

Motion Renamed(Motion m) {
  for (int j = 0; j < m.skeleton.joint_count(); ++j)
    m.skeleton.joints[j].name = "J" + std::to_string(j);
  return m;
}

TEST(JointMapHierarchy, RenamedLafan1GivesTheNameMap) {
  const Motion original = ReadBvhFile(kExample);
  const JointMap by_names = FindJointMap(original);
  ASSERT_EQ(by_names.found_by, "names (LaFAN1)");
  EXPECT_EQ(by_names.unmapped(original.skeleton).size(), 0u);
  const JointMap by_hierarchy = FindJointMap(Renamed(original));
  EXPECT_EQ(by_hierarchy.found_by, "hierarchy");
  EXPECT_EQ(by_hierarchy.joint, by_names.joint);
  EXPECT_EQ(by_hierarchy.slot_found_by[kThighL], "hierarchy");
  EXPECT_EQ(by_hierarchy.slot_found_by[kSpine2], "chain");
}

// Left is up x forward: turning the feet round swaps which thigh and arm are the left ones.
TEST(JointMapHierarchy, LeftAndRightFromTheFeet) {
  const HumanoidNames n = MotionBuilderNames("", "Toe");
  for (double facing : {1.0, -1.0}) {
    const Motion named = Humanoid(n, facing);
    const Motion m = Renamed(named);
    const JointMap map = FindJointMap(m);
    EXPECT_EQ(map.found_by, "hierarchy");
    const std::string left = facing > 0 ? "Left" : "Right";
    const std::string right = facing > 0 ? "Right" : "Left";
    EXPECT_EQ(map.joint[kThighL], named.skeleton.find(left + "UpLeg")) << facing;
    EXPECT_EQ(map.joint[kToeR], named.skeleton.find(right + "Toe")) << facing;
    EXPECT_EQ(map.joint[kClavicleL], named.skeleton.find(left + "Shoulder")) << facing;
    EXPECT_EQ(map.joint[kHandR], named.skeleton.find(right + "Hand")) << facing;
    EXPECT_EQ(map.joint[kHead], named.skeleton.find("Head"));
    EXPECT_EQ(map.spine_count(), 3);
  }
}

// Names that leave a slot empty (a head called "Skull") get it from the hierarchy.
TEST(JointMapHierarchy, FillsWhatNamesLeaveEmpty) {
  HumanoidNames n = MotionBuilderNames("", "Toe");
  n.head = "Skull";
  const Motion m = Humanoid(n);
  const JointMap map = FindJointMap(m);
  EXPECT_EQ(map.found_by, "names (LaFAN1) and hierarchy");
  EXPECT_EQ(map.joint[kHead], m.skeleton.find("Skull"));
  EXPECT_EQ(map.slot_found_by[kHead], "hierarchy");
  EXPECT_EQ(map.joint[kNeck1], m.skeleton.find("Neck"));
  EXPECT_EQ(map.slot_found_by[kPelvis], "name");
}

// Four legs and a level spine: the hind legs' joint has a "chest" with two more legs and a
// neck, which a humanoid's would be but for the spine that does not rise.
TEST(JointMapHierarchy, RefusesAQuadruped) {
  RigBuilder rig;
  rig.Add("J0", "", Vec3(0, 60, 0));
  for (double x : {8.0, -8.0}) {
    const std::string s = x > 0 ? "a" : "b";
    rig.Add("hind1" + s, "J0", Vec3(x, -5, 0));
    rig.Add("hind2" + s, "hind1" + s, Vec3(0, -25, 0));
    rig.Add("hind3" + s, "hind2" + s, Vec3(0, -25, 5));
    rig.End("hind3" + s, Vec3(0, -5, 5));
  }
  rig.Add("back1", "J0", Vec3(0, 0, 20));
  rig.Add("back2", "back1", Vec3(0, 0, 20));
  rig.Add("withers", "back2", Vec3(0, 2, 20));
  for (double x : {8.0, -8.0}) {
    const std::string s = x > 0 ? "a" : "b";
    rig.Add("fore1" + s, "withers", Vec3(x, -5, 0));
    rig.Add("fore2" + s, "fore1" + s, Vec3(0, -25, 0));
    rig.Add("fore3" + s, "fore2" + s, Vec3(0, -25, 5));
    rig.End("fore3" + s, Vec3(0, -5, 5));
  }
  rig.Add("neck", "withers", Vec3(0, 10, 10));
  rig.Add("skull", "neck", Vec3(0, 10, 10));
  rig.End("skull", Vec3(0, 0, 15));
  const std::string e = ErrorOf([&] { FindJointMap(rig.Build()); });
  EXPECT_EQ(e,
            "not a humanoid rig: no pelvis with two legs and a spine rising to a chest with two "
            "arms and a head (joints with two leg chains below them: J0: its spine to withers "
            "does not rise (a quadruped?); withers: no chest with two arms and a head "
            "above it)");
}

TEST(JointMapHierarchy, RefusesAProp) {
  RigBuilder rig;
  rig.Add("Pole", "", Vec3(0, 200, 0));
  std::string parent = "Pole";
  for (int i = 1; i < 6; ++i) {
    const std::string name = "Link" + std::to_string(i);
    rig.Add(name, parent, Vec3(0, -30, 0));
    parent = name;
  }
  rig.End(parent, Vec3(0, -10, 0));
  const std::string e = ErrorOf([&] { FindJointMap(rig.Build()); });
  EXPECT_EQ(e,
            "not a humanoid rig: no two leg chains (3+ joints going down at frame 0) below a "
            "pelvis (joints with one such chain below them: Pole, Link1, Link2)");
}

// A rig whose names match a few slots but that is no humanoid says both what names found and
// why the hierarchy failed, on one line.
TEST(JointMapHierarchy, PartialNamesOnANonHumanoid) {
  RigBuilder rig;
  rig.Add("Hips", "", Vec3(0, 100, 0));
  rig.Add("Head", "Hips", Vec3(0, 50, 0));
  rig.End("Head", Vec3(0, 10, 0));
  const std::string e = ErrorOf([&] { FindJointMap(rig.Build()); });
  EXPECT_EQ(e.rfind("not a humanoid rig: by names (best match LaFAN1, 2 slots): no joint for "
                    "required slot(s) upper_arm_l, forearm_l, upper_arm_r, forearm_r, thigh_l, "
                    "shin_l, foot_l, thigh_r, shin_r, foot_r; by the hierarchy: no two leg "
                    "chains",
                    0),
            0u)
      << e;
  EXPECT_EQ(e.find('\n'), std::string::npos);
}

// --- ValidateJointMap ------------------------------------------------------------------------

TEST(JointMapValidate, RefusesBrokenMaps) {
  const Motion m = ReadBvhFile(kExample);
  const Skeleton& s = m.skeleton;
  const JointMap good = FindJointMap(m);
  EXPECT_NO_THROW(ValidateJointMap(good, s, "x"));

  JointMap crossed = good;  // each shin below the other side's thigh
  crossed.joint[kShinL] = s.find("RightLeg");
  crossed.joint[kShinR] = s.find("LeftLeg");
  EXPECT_EQ(ErrorOf([&] { ValidateJointMap(crossed, s, "rig.bvh"); }),
            "rig.bvh: joint map: shin_l 'RightLeg' is not below thigh_l 'LeftUpLeg' in the "
            "hierarchy");

  JointMap missing = good;
  missing.joint[kHead] = -1;
  missing.joint[kFootR] = -1;
  EXPECT_EQ(ErrorOf([&] { ValidateJointMap(missing, s, "rig.bvh"); }),
            "rig.bvh: joint map: no joint for required slot(s) head, foot_r");

  JointMap hole = good;
  hole.joint[kSpine2] = -1;
  EXPECT_EQ(ErrorOf([&] { ValidateJointMap(hole, s, "rig.bvh"); }),
            "rig.bvh: joint map: spine3 is mapped but spine2 is not");

  JointMap twice = good;
  twice.joint[kToeL] = twice.joint[kFootL];
  EXPECT_EQ(ErrorOf([&] { ValidateJointMap(twice, s, "rig.bvh"); }),
            "rig.bvh: joint map: joint 'LeftFoot' fills both foot_l and toe_l");

  JointMap outside = good;
  outside.joint[kHandL] = 22;
  EXPECT_EQ(ErrorOf([&] { ValidateJointMap(outside, s, "rig.bvh"); }),
            "rig.bvh: joint map: slot hand_l holds joint index 22, not a joint of the 22-joint "
            "skeleton");

  JointMap arm_on_hips = good;  // a forearm must hang below its upper arm
  arm_on_hips.joint[kUpperArmL] = s.find("LeftHand");
  arm_on_hips.joint[kHandL] = -1;
  arm_on_hips.joint[kForearmL] = s.find("LeftArm");
  EXPECT_EQ(ErrorOf([&] { ValidateJointMap(arm_on_hips, s, "rig.bvh"); }),
            "rig.bvh: joint map: forearm_l 'LeftArm' is not below upper_arm_l 'LeftHand' in the "
            "hierarchy");
}

// --- Map files -------------------------------------------------------------------------------

class JointMapFile : public ::testing::Test {
 protected:
  void SetUp() override {
    folder_ = std::string(SILK_TEST_TMP) + "/joint_map_" +
              ::testing::UnitTest::GetInstance()->current_test_info()->name();
    fs::create_directories(folder_);
  }
  void TearDown() override { fs::remove_all(folder_); }
  std::string Write(const std::string& text) {
    const std::string path = folder_ + "/map.txt";
    std::ofstream(path) << text;
    return path;
  }
  std::string ErrorFor(const std::string& text) {
    const std::string path = Write(text);
    const std::string e = ErrorOf([&] { ReadJointMapFile(path, example_); });
    EXPECT_EQ(e.rfind(path + ":", 0), 0u) << e;
    return e.substr(path.size());
  }
  std::string folder_;
  Motion example_ = ReadBvhFile(kExample);
};

TEST_F(JointMapFile, OverridesTheAutomaticMap) {
  const Skeleton& s = example_.skeleton;
  // The neck joint as the head: the neck chain (now empty) follows; the old head is unmapped.
  const std::string path = Write("# test\n\nNeck   head   # the head\n- toe_l\n");
  const JointMap map = ReadJointMapFile(path, example_);
  EXPECT_EQ(map.joint[kHead], s.find("Neck"));
  EXPECT_EQ(map.slot_found_by[kHead], "file line 3");
  EXPECT_EQ(map.neck_count(), 0);
  EXPECT_EQ(map.joint[kToeL], -1);
  EXPECT_EQ(map.joint[kToeR], s.find("RightToe"));
  EXPECT_EQ(map.joint[kSpine3], s.find("Spine2"));
  EXPECT_EQ(map.found_by, "file map.txt, the rest by names (LaFAN1)");
  EXPECT_EQ(UnmappedNames(map, s), "LeftToe Head");
}

TEST_F(JointMapFile, AChainTheFileNamesIsTakenWhole) {
  // spine1 and spine2 only: Spine2 is left out; the neck still comes from the hierarchy.
  const Skeleton& s = example_.skeleton;
  const std::string path = Write("Spine spine\n\"Spine1\" spine2\n");
  const JointMap map = ReadJointMapFile(path, example_);
  EXPECT_EQ(map.spine_count(), 2);
  EXPECT_EQ(map.joint[kSpine2], s.find("Spine1"));
  EXPECT_EQ(map.joint[kNeck1], s.find("Neck"));
  EXPECT_EQ(UnmappedNames(map, s), "Spine2");
}

TEST_F(JointMapFile, ErrorsNameTheLine) {
  EXPECT_EQ(ErrorFor("LeftUpLeg thigh_l\n\nNope head\n"),
            ":3: no joint 'Nope' in the skeleton (22 joints; names are case-sensitive)");
  EXPECT_EQ(ErrorFor("LeftForeArm elbow_l\n"),
            ":1: unknown slot 'elbow_l' (pelvis, spine1..spine6, neck1..neck3, head, clavicle_l, "
            "upper_arm_l, forearm_l, hand_l, thigh_l, shin_l, foot_l, toe_l, the same with _r)");
  EXPECT_EQ(ErrorFor("LeftUpLeg thigh_l\n# again\nLeftLeg THIGH_L\n"),
            ":3: slot thigh_l given twice (also on line 1)");
  EXPECT_EQ(ErrorFor("Spine spine1\nSpine spine2\n"),
            ":2: joint 'Spine' given twice (also on line 1)");
  EXPECT_EQ(ErrorFor("Spine spine\nSpine1 spine1\n"),
            ":2: slot spine1 given twice (also on line 1)");
  EXPECT_EQ(ErrorFor("Hips\n"), ":1: expected `rig_joint slot`, found 1 field(s)");
  EXPECT_EQ(ErrorFor("\"Left Foot foot_l\n"),
            ":1: unterminated \" (a joint name with spaces goes in double quotes)");
  // The map the file makes is validated, with the line of the slot at fault.
  EXPECT_EQ(ErrorFor("RightLeg shin_l\nLeftLeg shin_r\n"),
            ":1: joint map: shin_l 'RightLeg' is not below thigh_l 'LeftUpLeg' in the hierarchy");
  // A joint moved away leaves its old slot empty.
  EXPECT_EQ(ErrorFor("LeftLeg toe_l\n"), ": joint map: no joint for required slot(s) shin_l");
}

TEST_F(JointMapFile, QuotedNamesWithSpaces) {
  HumanoidNames n;
  n.pelvis = "Bip01 Pelvis";
  n.spine = {"Bip01 Spine"};
  n.neck = {};
  n.head = "Bip01 Head";
  for (int side = 0; side < 2; ++side) {
    const std::string s = side == 0 ? "Bip01 L " : "Bip01 R ";
    n.upper_arm[side] = s + "UpperArm";
    n.forearm[side] = s + "Forearm";
    n.hand[side] = s + "Hand";
    n.thigh[side] = s + "Thigh";
    n.shin[side] = s + "Calf";
    n.foot[side] = s + "Foot";
  }
  example_ = Humanoid(n);
  const std::string path = Write("\"Bip01 L Hand\" forearm_l\n\"Bip01 L Forearm\" hand_l\n");
  EXPECT_EQ(ErrorOf([&] { ReadJointMapFile(path, example_); }),
            path +
                ":2: joint map: hand_l 'Bip01 L Forearm' is not below forearm_l 'Bip01 L Hand' "
                "in the hierarchy");
  const JointMap map =
      ReadJointMapFile(Write("\"Bip01 L Hand\" hand_l  # same as by name\n"), example_);
  EXPECT_EQ(map.joint[kHandL], example_.skeleton.find("Bip01 L Hand"));
  EXPECT_EQ(map.slot_found_by[kHandL], "file line 1");
  EXPECT_EQ(map.joint[kClavicleL], -1);
}

}  // namespace
}  // namespace silk
