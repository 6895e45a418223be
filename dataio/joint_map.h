#pragma once

// Joint maps: which joint of a rig plays which humanoid slot (docs/retargeting.md). A map is
// found by name for the common naming conventions, by the hierarchy where names fail, or read
// from a file of `rig_joint slot` lines; retargeting (dataio/retarget.h) carries motion between
// two rigs slot by slot.
//
// Implemented in dataio/joint_map.cpp; tested by tests/unit_joint_map_test.cpp (synthetic rigs)
// and tests/data_joint_map_test.cpp (the shared clips of every convention with a real file).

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
  kSpine1,
  kSpine2,
  kSpine3,
  kSpine4,
  kSpine5,
  kSpine6,
  kNeck1,
  kNeck2,
  kNeck3,
  kHead,
  kClavicleL,
  kUpperArmL,
  kForearmL,
  kHandL,
  kClavicleR,
  kUpperArmR,
  kForearmR,
  kHandR,
  kThighL,
  kShinL,
  kFootL,
  kToeL,
  kThighR,
  kShinR,
  kFootR,
  kToeR,
  kSlotCount
};
inline constexpr int kMaxSpineSlots = 6;
inline constexpr int kMaxNeckSlots = 3;

// "pelvis", "spine1" .. "spine6", "neck1" .. "neck3", "head", "clavicle_l", "upper_arm_l",
// "forearm_l", "hand_l", "thigh_l", "shin_l", "foot_l", "toe_l", and the same with _r.
const char* SlotName(int slot);
// The slot of a name (SlotName's, any case; "spine" = spine1, "neck" = neck1), -1 if none.
int ParseSlotName(const std::string& name);
// The slots every map must fill: pelvis, head, and per side upper arm, forearm, thigh, shin,
// foot (clavicles, hands, toes, spine and neck joints are optional: the Blender metarig's arms
// end in a forearm with an End Site, as many rigs' legs end in a foot).
bool IsRequiredSlot(int slot);

struct JointMap {
  std::array<int, kSlotCount> joint;  // joint index per slot, -1 where the rig has none
  std::string found_by;               // how: "names (Mixamo)", "hierarchy", "file map.txt", ...
  // How each filled slot was found: "name", "hierarchy", "chain" (a spine or neck joint between
  // mapped slots), "file line N"; empty for an empty slot.
  std::array<std::string, kSlotCount> slot_found_by;

  JointMap() { joint.fill(-1); }
  int spine_count() const;             // spine slots filled (0 .. kMaxSpineSlots)
  int neck_count() const;              // neck slots filled
  int slot_of(int joint_index) const;  // the joint's slot, -1 if unmapped
  // Joints of `skeleton` that no slot names (fingers, twist bones, props, a top root above the
  // pelvis), in joint order.
  std::vector<int> unmapped(const Skeleton& skeleton) const;
};

// A joint name as name matching sees it: `name_space` is what precedes the last ':'
// ("mixamorig"); the side comes from a token of its own ("UpperLeg_L", "thigh.L", "L_Hip",
// "CC_Base_L_Thigh", "Bip01 L Foot"), else a Left/Right prefix or suffix ("LeftUpLeg",
// "HandRight"), else a glued l/r before a known base name ("lfemur", "LHipJoint", but not
// "lowerback"); `base` is the rest in lower case without the separators '_', '.', ' ', '-'
// and without a Biped prefix ("Bip01 L Thigh" -> "thigh", "spine.001" -> "spine001").
enum JointSide : int { kNoSide, kLeftSide, kRightSide };
struct NameParts {
  std::string name_space;
  JointSide side = kNoSide;
  std::string base;
};
NameParts SplitJointName(const std::string& name);

// The map of a rig by its joint names, for these conventions: LaFAN1 (LeftUpLeg, LeftLeg,
// LeftToe, Spine..Spine2), Bandai Namco (UpperLeg_L, Toes_R, Chest), CMU's 31-joint conversion
// (LHipJoint, LeftUpLeg, LThumb), CMU cgspeed (LeftHip, LeftKnee, lhand), MotionBuilder-style
// (LeftUpLeg, Spine..Spine3), CMU ASF (root, lfemur, ltibia, rhumerus, thorax), Blender's
// metarig (pelvis, thigh.L, shin.L, spine.001), Mixamo (mixamorig:LeftUpLeg, any prefix),
// Unreal's mannequin (pelvis, thigh_l, calf_l, spine_01), SMPL (L_Hip, L_Knee, Spine1),
// Rokoko (LeftThigh, LeftShin), 3ds Max Biped (Bip01 L Thigh), Character Creator
// (CC_Base_L_Thigh). Names are compared as SplitJointName gives them; the convention that
// fills the most required slots, then the most slots, then knows the most joints, decides.
// Names give the pelvis, head and limbs; the spine and neck chains always come from the
// hierarchy: the spine is every joint below the pelvis up to the chest (the joint where the
// head's and both arms' branches part, so a Biped's "Bip01 Neck", which the clavicles hang
// from, is its top spine joint), the neck every joint between the chest and the head. A chain
// longer than its slots keeps its first joints and its top one (spine1..spine5 and the chest
// in spine6); the rest stay unmapped. Joints between the pelvis and a thigh (CMU's LHipJoint,
// Character Creator's CC_Base_Pelvis: the pelvis is CC_Base_Hip, which legs and spine share)
// and a top root above the pelvis (joint_Root, RL_BoneRoot, ASF's root) stay unmapped.
// Where names leave required slots empty, the hierarchy decides (docs/retargeting.md), on the
// pose of frame 0 with +Y up; where that shows no humanoid, on 8 more frames spread over the
// clip, then the same with +Z up (found_by says "hierarchy (Z up, frame N)"). The pelvis is a
// joint with two leg chains below it (3+ joints, each with one child but for short side
// branches such as twist bones, going down by 40 % of their length; or two such chains where
// a child of it parts, as below Character Creator's CC_Base_Pelvis) and a chain rising (60
// degrees or more: a quadruped's level spine is refused) to the chest, the joint where the
// chain ends, with three or more children: two arm chains (3+ joints, the best mirrored pair)
// and, the largest other one, the neck and head (the head ends that chain of single
// children, a helper at the head's own place not counted). Thigh and shin are a leg chain's
// two longest consecutive bones; an arm chain of 4+ joints is clavicle, upper arm, forearm,
// hand, one of 3 is upper arm, forearm, hand (clavicle, upper arm, forearm where the last
// ends in a forearm-long End Site bone). Left is up x forward, forward the horizontal
// direction from the feet to the toes (else to the feet's End Sites, else the knees' bend).
// Mixamo's HeadTop_End would be taken for the head by the hierarchy (names find Mixamo).
// Throws a one-line silk::Error "not a humanoid rig: ..." naming what is missing (no two
// legs, no chest with arms and a head, a level spine) for a rig that is not one; callers put
// the clip's name in front.
JointMap FindJointMap(const Motion& motion);
// A map file: one `rig_joint slot` pair a line (whitespace-separated; a joint name with spaces
// in double quotes), '#' starts a comment, blank lines ignored. Slots it does not name are
// taken from FindJointMap where that finds them (the file overrides). One-line silk::Error
// "FILE:LINE: ..." for a joint the skeleton lacks, an unknown slot, a slot or joint given
// twice; and ValidateJointMap's errors.
// A file line "- slot" keeps that slot empty. The spine and neck chains follow the file's
// pelvis, head and arms unless it names a spine or neck slot; then the chains it names are
// taken as given whole.
JointMap ReadJointMapFile(const std::string& path, const Motion& motion);
// Throws a one-line silk::Error unless every required slot is filled, chains have no holes, no
// joint fills two slots, and each slot's joint lies below its parent slot's joint (thigh below
// pelvis, shin below thigh, spine2 below spine1, ...).
void ValidateJointMap(const JointMap& map, const Skeleton& skeleton, const std::string& where);

}  // namespace silk
