#pragma once

// Joint maps: which joint of a rig plays which humanoid slot (docs/retargeting.md). A map is
// found by name for the common naming conventions, by the hierarchy where names fail, or read
// from a file of `rig_joint slot` lines; retargeting (dataio/retarget.h) carries motion between
// two rigs slot by slot.

#include <array>
#include <string>
#include <vector>

#include "dataio/skeleton.h"

namespace silk {

// The humanoid slots. The spine chain (spine1 just above the pelvis, up to the joint the neck
// and the clavicles hang from) and the neck chain (neck1 first) may have several joints; a rig
// fills as many of them as it has, from 1 up, without holes.
enum Slot : int {
  kPelvis,
  kSpine1, kSpine2, kSpine3, kSpine4, kSpine5, kSpine6,
  kNeck1, kNeck2, kNeck3,
  kHead,
  kClavicleL, kUpperArmL, kForearmL, kHandL,
  kClavicleR, kUpperArmR, kForearmR, kHandR,
  kThighL, kShinL, kFootL, kToeL,
  kThighR, kShinR, kFootR, kToeR,
  kSlotCount
};
inline constexpr int kMaxSpineSlots = 6;
inline constexpr int kMaxNeckSlots = 3;

// "pelvis", "spine1" .. "spine6", "neck1" .. "neck3", "head", "clavicle_l", "upper_arm_l",
// "forearm_l", "hand_l", "thigh_l", "shin_l", "foot_l", "toe_l", and the same with _r.
const char* SlotName(int slot);
// The slot of a name (SlotName's, any case; "spine" = spine1, "neck" = neck1), -1 if none.
int ParseSlotName(const std::string& name);
// The slots every map must fill: pelvis, head, and per side upper arm, forearm, hand, thigh,
// shin, foot (clavicles, toes, spine and neck joints are optional).
bool IsRequiredSlot(int slot);

struct JointMap {
  std::array<int, kSlotCount> joint;  // joint index per slot, -1 where the rig has none
  std::string found_by;  // how: "names (Mixamo)", "hierarchy", "file map.txt", ...
  // How each filled slot was found: "name", "hierarchy", "chain" (a spine or neck joint between
  // mapped slots), "file line N"; empty for an empty slot.
  std::array<std::string, kSlotCount> slot_found_by;

  JointMap() { joint.fill(-1); }
  int spine_count() const;  // spine slots filled (0 .. kMaxSpineSlots)
  int neck_count() const;   // neck slots filled
  int slot_of(int joint_index) const;  // the joint's slot, -1 if unmapped
  // Joints of `skeleton` that no slot names (fingers, twist bones, props, a top root above the
  // pelvis), in joint order.
  std::vector<int> unmapped(const Skeleton& skeleton) const;
};

// The map of a rig by its joint names, for these conventions: LaFAN1 (LeftUpLeg, LeftLeg,
// LeftToe, Spine..Spine2), Bandai Namco (UpperLeg_L, Toes_R, Chest), CMU's 31-joint conversion
// (LHipJoint, LeftUpLeg, LThumb), CMU cgspeed (LeftHip, LeftKnee, lhand), MotionBuilder-style
// (LeftUpLeg, Spine..Spine3), CMU ASF (root, lfemur, ltibia, rhumerus, thorax), Blender's
// metarig (pelvis, thigh.L, shin.L, spine.001), Mixamo (mixamorig:LeftUpLeg, any prefix),
// Unreal's mannequin (pelvis, thigh_l, calf_l, spine_01), SMPL (L_Hip, L_Knee, Spine1),
// Rokoko (LeftThigh, LeftShin), 3ds Max Biped (Bip01 L Thigh), Character Creator
// (CC_Base_L_Thigh). Where names leave required slots empty, the hierarchy decides: the pelvis
// is the joint with two leg chains and a chain up to the chest, whose three branches are the
// two arms and the neck/head; left and right by name tokens, else by the geometry of frame 0.
// Throws a one-line silk::Error naming what is missing for a rig that is not a humanoid (no
// two legs, no two arms, no head).
JointMap FindJointMap(const Motion& motion);
// A map file: one `rig_joint slot` pair a line (whitespace-separated; a joint name with spaces
// in double quotes), '#' starts a comment, blank lines ignored. Slots it does not name are
// taken from FindJointMap where that finds them (the file overrides). One-line silk::Error
// "FILE:LINE: ..." for a joint the skeleton lacks, an unknown slot, a slot or joint given
// twice; and ValidateJointMap's errors.
JointMap ReadJointMapFile(const std::string& path, const Motion& motion);
// Throws a one-line silk::Error unless every required slot is filled, chains have no holes, no
// joint fills two slots, and each slot's joint lies below its parent slot's joint (thigh below
// pelvis, shin below thigh, spine2 below spine1, ...).
void ValidateJointMap(const JointMap& map, const Skeleton& skeleton, const std::string& where);

}  // namespace silk
