#include "dataio/joint_map.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <tuple>

#include "dataio/fk.h"
#include "lib/util/atomic_file.h"
#include "lib/util/error.h"
#include "lib/util/text.h"

namespace silk {

namespace {

constexpr const char* kSlotNames[kSlotCount] = {
    "pelvis", "spine1",     "spine2",      "spine3",    "spine4",     "spine5",      "spine6",
    "neck1",  "neck2",      "neck3",       "head",      "clavicle_l", "upper_arm_l", "forearm_l",
    "hand_l", "clavicle_r", "upper_arm_r", "forearm_r", "hand_r",     "thigh_l",     "shin_l",
    "foot_l", "toe_l",      "thigh_r",     "shin_r",    "foot_r",     "toe_r"};

// ---------------------------------------------------------------------------------------------
// Names

// The per-side slots in one order for both sides: slot = LimbSlot(limb, side).
enum Limb { kClavicle, kUpperArm, kForearm, kHand, kThigh, kShin, kFoot, kToe, kLimbCount };

constexpr int kLeft = kLeftSide;
constexpr int kRight = kRightSide;

int LimbSlot(int limb, int side) {
  static constexpr int kLeftSlots[kLimbCount] = {kClavicleL, kUpperArmL, kForearmL, kHandL,
                                                 kThighL,    kShinL,     kFootL,    kToeL};
  static constexpr int kRightSlots[kLimbCount] = {kClavicleR, kUpperArmR, kForearmR, kHandR,
                                                  kThighR,    kShinR,     kFootR,    kToeR};
  return side == kLeft ? kLeftSlots[limb] : kRightSlots[limb];
}

// A naming convention: the normalised base names (see NameParts) of its slots, alternatives in
// order of preference, and of its other joints (so that conventions sharing slot names, e.g.
// CMU's 31-joint conversion and MotionBuilder's, are told apart by the rest of the rig).
struct Convention {
  const char* name;
  std::vector<std::string> pelvis;
  std::vector<std::string> head;
  std::array<std::vector<std::string>, kLimbCount> limb;  // clavicle .. toe, sideless bases
  std::vector<std::string> other;
};

// The conventions as text: the pelvis's and head's base names, then the eight limb slots
// (clavicle, upper arm, forearm, hand, thigh, shin, foot, toe), then the other joints' base
// names; '|' separates alternatives, the preferred one first. In order of preference where two
// match a rig equally well.
struct ConventionText {
  const char* name;
  const char* pelvis;
  const char* head;
  const char* limbs;
  const char* other;
};
constexpr ConventionText kConventionTexts[] = {
    {"LaFAN1", "hips", "head", "shoulder arm forearm hand upleg leg foot toe",
     "spine spine1 spine2 neck"},
    {"Bandai Namco", "hips", "head", "shoulder upperarm lowerarm hand upperleg lowerleg foot toes",
     "jointroot spine chest neck"},
    {"CMU 31-joint", "hips", "head", "shoulder arm forearm hand upleg leg foot toebase",
     "hipjoint lowerback spine spine1 neck neck1 fingerbase handindex1 thumb"},
    {"CMU cgspeed", "hips", "head", "collar shoulder elbow wrist hip knee ankle toe",
     "hipjoint lowerback chest chest2 lowerneck neck hand fingers thumb"},
    {"MotionBuilder", "hips", "head", "shoulder arm forearm hand upleg leg foot toebase|toe",
     "spine spine1 spine2 spine3 neck neck1 headtopend handend handthumb1 handindex1 "
     "handmiddle1 handring1 handpinky1 toeend"},
    {"CMU ASF", "pelvis|root", "head", "clavicle humerus radius wrist|hand femur tibia foot toes",
     "root hipjoint lowerback upperback thorax lowerneck upperneck hand fingers thumb"},
    {"Blender metarig", "pelvis|spine", "head|spine006|face",
     "shoulder upperarm forearm hand thigh shin foot toe",
     "spine spine001 spine002 spine003 spine004 spine005 neck pelvis face breast heel02"},
    {"Unreal mannequin", "pelvis", "head", "clavicle upperarm lowerarm hand thigh calf foot ball",
     "root spine01 spine02 spine03 spine04 spine05 neck01 neck02 upperarmtwist01 "
     "lowerarmtwist01 thightwist01 calftwist01 ikfootroot ikhandroot"},
    {"SMPL", "pelvis", "head", "collar shoulder elbow wrist hip knee ankle foot",
     "spine1 spine2 spine3 neck hand"},
    {"Rokoko", "hips", "head", "shoulder arm forearm hand thigh shin foot toe",
     "spine spine1 spine2 spine3 spine4 neck"},
    // "Bip01" itself has an empty base name.
    {"3ds Max Biped", "pelvis", "head", "clavicle upperarm forearm hand thigh calf foot toe0",
     "| spine spine1 spine2 spine3 neck neck1 headnub toe0nub"},
    {"Character Creator", "ccbasehip", "ccbasehead",
     "ccbaseclavicle ccbaseupperarm ccbaseforearm ccbasehand ccbasethigh ccbasecalf ccbasefoot "
     "ccbasetoebase",
     "rlboneroot ccbasepelvis ccbasewaist ccbasespine01 ccbasespine02 ccbasenecktwist01 "
     "ccbasenecktwist02 ccbasethightwist01 ccbasecalftwist01 ccbaseupperarmtwist01 "
     "ccbaseforearmtwist01 ccbasetoebasesharebone"},
};

std::vector<std::string> Split(const std::string& text, char separator) {
  std::vector<std::string> parts;
  std::string part;
  for (char c : text) {
    if (c == separator) {
      parts.push_back(part);
      part.clear();
    } else {
      part += c;
    }
  }
  parts.push_back(part);
  return parts;
}

const std::vector<Convention>& Conventions() {
  static const std::vector<Convention> kConventions = [] {
    std::vector<Convention> list;
    for (const ConventionText& t : kConventionTexts) {
      Convention c;
      c.name = t.name;
      c.pelvis = Split(t.pelvis, '|');
      c.head = Split(t.head, '|');
      const std::vector<std::string> limbs = Split(t.limbs, ' ');
      for (int limb = 0; limb < kLimbCount; ++limb) c.limb[limb] = Split(limbs.at(limb), '|');
      for (const std::string& other : Split(t.other, ' ')) {
        for (const std::string& name : Split(other, '|')) c.other.push_back(name);
      }
      list.push_back(c);
    }
    return list;
  }();
  return kConventions;
}

// Every base name of every convention: a glued one-letter side ("lfemur", "LHipJoint",
// "rhand") counts only where the rest is one of these, so "lowerback" and "root" keep theirs.
const std::set<std::string>& KnownBases() {
  static const std::set<std::string> kKnown = [] {
    std::set<std::string> known;
    for (const Convention& c : Conventions()) {
      for (const auto& list : c.limb) known.insert(list.begin(), list.end());
      known.insert(c.pelvis.begin(), c.pelvis.end());
      known.insert(c.head.begin(), c.head.end());
      known.insert(c.other.begin(), c.other.end());
    }
    known.erase("");
    return known;
  }();
  return kKnown;
}


bool StartsWith(const std::string& text, const std::string& prefix) {
  return text.size() > prefix.size() && text.compare(0, prefix.size(), prefix) == 0;
}
bool EndsWithLonger(const std::string& text, const std::string& suffix) {
  return text.size() > suffix.size() &&
         text.compare(text.size() - suffix.size(), suffix.size(), suffix) == 0;
}

bool IsBipedToken(const std::string& token) {  // "bip01", "bip001"
  if (token.size() < 4 || token.compare(0, 3, "bip") != 0) return false;
  return std::all_of(token.begin() + 3, token.end(),
                     [](char c) { return std::isdigit(static_cast<unsigned char>(c)); });
}

}  // namespace

NameParts SplitJointName(const std::string& name) {
  NameParts parts;
  std::string rest = name;
  const size_t colon = rest.rfind(':');
  if (colon != std::string::npos) {
    parts.name_space = rest.substr(0, colon);
    rest = rest.substr(colon + 1);
  }
  std::vector<std::string> tokens;
  std::string token;
  for (char c : rest) {
    if (c == '_' || c == '.' || c == ' ' || c == '-' || c == '\t') {
      if (!token.empty()) tokens.push_back(Lower(token));
      token.clear();
    } else {
      token += c;
    }
  }
  if (!token.empty()) tokens.push_back(Lower(token));
  // A Biped prefix ("Bip01 L Thigh", "ValveBiped.Bip01_L_Thigh") and whatever precedes it.
  for (size_t i = 0; i < tokens.size(); ++i) {
    if (IsBipedToken(tokens[i])) {
      tokens.erase(tokens.begin(), tokens.begin() + static_cast<std::ptrdiff_t>(i) + 1);
      break;
    }
  }
  // A side token of its own: "UpperLeg_L", "thigh.L", "L_Hip", "CC_Base_L_Thigh", "Bip01 L Foot".
  for (size_t i = 0; i < tokens.size() && parts.side == kNoSide; ++i) {
    const std::string& t = tokens[i];
    if (t == "l" || t == "left") parts.side = kLeftSide;
    if (t == "r" || t == "right") parts.side = kRightSide;
    if (parts.side != kNoSide) tokens.erase(tokens.begin() + static_cast<std::ptrdiff_t>(i));
  }
  // A side glued to the first or last token: "LeftUpLeg", "RightHand", "HandLeft".
  if (parts.side == kNoSide && !tokens.empty()) {
    std::string& first = tokens.front();
    std::string& last = tokens.back();
    if (StartsWith(first, "left")) {
      parts.side = kLeftSide;
      first.erase(0, 4);
    } else if (StartsWith(first, "right")) {
      parts.side = kRightSide;
      first.erase(0, 5);
    } else if (EndsWithLonger(last, "left")) {
      parts.side = kLeftSide;
      last.erase(last.size() - 4);
    } else if (EndsWithLonger(last, "right")) {
      parts.side = kRightSide;
      last.erase(last.size() - 5);
    }
  }
  std::string base;
  for (const std::string& t : tokens) base += t;
  // A glued one-letter side: "lfemur", "LHipJoint", "RFingers", "rhand".
  if (parts.side == kNoSide && base.size() > 1 && (base[0] == 'l' || base[0] == 'r') &&
      KnownBases().count(base.substr(1))) {
    parts.side = base[0] == 'l' ? kLeftSide : kRightSide;
    base.erase(0, 1);
  }
  parts.base = base;
  return parts;
}

namespace {

// ---------------------------------------------------------------------------------------------
// The skeleton's structure

struct Tree {
  std::vector<std::vector<int>> children;
  std::vector<int> depth;
  std::vector<int> size;  // joints in the subtree, the joint included

  explicit Tree(const Skeleton& skeleton) {
    const int n = skeleton.joint_count();
    children.resize(n);
    depth.assign(n, 0);
    size.assign(n, 1);
    for (int j = 0; j < n; ++j) {
      const int p = skeleton.joints[j].parent;
      if (p >= 0) {
        children[p].push_back(j);
        depth[j] = depth[p] + 1;
      }
    }
    for (int j = n - 1; j >= 0; --j) {
      const int p = skeleton.joints[j].parent;
      if (p >= 0) size[p] += size[j];
    }
  }
};

// Whether `joint` lies strictly below `ancestor`.
bool IsBelow(const Skeleton& skeleton, int joint, int ancestor) {
  for (int j = skeleton.joints[joint].parent; j >= 0; j = skeleton.joints[j].parent) {
    if (j == ancestor) return true;
  }
  return false;
}

// The lowest joint that all of `joints` are at or below; -1 if they share no root.
int CommonAncestor(const Skeleton& skeleton, const std::vector<int>& joints) {
  if (joints.empty()) return -1;
  int common = joints[0];
  for (size_t i = 1; i < joints.size() && common >= 0; ++i) {
    const int j = joints[i];
    while (common >= 0 && common != j && !IsBelow(skeleton, j, common)) {
      common = skeleton.joints[common].parent;
    }
  }
  return common;
}

// The joints strictly below `top` down to `bottom`, `bottom` included, top to bottom.
std::vector<int> PathBetween(const Skeleton& skeleton, int top, int bottom) {
  std::vector<int> path;
  for (int j = bottom; j >= 0 && j != top; j = skeleton.joints[j].parent) path.push_back(j);
  std::reverse(path.begin(), path.end());
  return path;
}

// Fills the spine and neck slots from the hierarchy: the spine is every joint below the pelvis
// up to the chest, the joint that the head's and both arms' branches part at; the neck is every
// joint between the chest and the head. A chain longer than its slots keeps its first joints
// and its last one (the chest, the top of the neck), which retargeting needs most; the joints
// left out stay unmapped.
void FillChains(const Skeleton& skeleton, JointMap& map) {
  for (int s = kSpine1; s <= kNeck3; ++s) {
    map.joint[s] = -1;
    map.slot_found_by[s].clear();
  }
  const int pelvis = map.joint[kPelvis];
  const int head = map.joint[kHead];
  const int arm_l = map.joint[kClavicleL] >= 0 ? map.joint[kClavicleL] : map.joint[kUpperArmL];
  const int arm_r = map.joint[kClavicleR] >= 0 ? map.joint[kClavicleR] : map.joint[kUpperArmR];
  if (pelvis < 0 || head < 0 || arm_l < 0 || arm_r < 0) return;
  const int chest = CommonAncestor(skeleton, {head, arm_l, arm_r});
  if (chest < 0 || (chest != pelvis && !IsBelow(skeleton, chest, pelvis))) return;
  auto fill = [&](std::vector<int> chain, int first_slot, int slots) {
    if (static_cast<int>(chain.size()) > slots) {
      const int last = chain.back();
      chain.resize(slots);
      chain.back() = last;
    }
    for (size_t i = 0; i < chain.size(); ++i) {
      map.joint[first_slot + static_cast<int>(i)] = chain[i];
      map.slot_found_by[first_slot + static_cast<int>(i)] = "chain";
    }
  };
  if (chest != pelvis) fill(PathBetween(skeleton, pelvis, chest), kSpine1, kMaxSpineSlots);
  if (head != chest && IsBelow(skeleton, head, chest)) {
    std::vector<int> neck = PathBetween(skeleton, chest, head);
    neck.pop_back();  // the head itself
    fill(neck, kNeck1, kMaxNeckSlots);
  }
}

// The structural parent of a slot: the joint of the nearest filled slot it must lie below
// (-1 for the pelvis, or where that slot is empty).
int ParentSlotJoint(const JointMap& map, int slot) {
  auto top_spine = [&] {
    for (int s = kSpine1 + kMaxSpineSlots - 1; s >= kSpine1; --s)
      if (map.joint[s] >= 0) return map.joint[s];
    return map.joint[kPelvis];
  };
  auto top_neck = [&] {
    for (int s = kNeck1 + kMaxNeckSlots - 1; s >= kNeck1; --s)
      if (map.joint[s] >= 0) return map.joint[s];
    return top_spine();
  };
  if (slot == kPelvis) return -1;
  if (slot == kSpine1) return map.joint[kPelvis];
  if (slot > kSpine1 && slot < kNeck1) return map.joint[slot - 1];
  if (slot == kNeck1) return top_spine();
  if (slot > kNeck1 && slot < kHead) return map.joint[slot - 1];
  if (slot == kHead) return top_neck();
  if (slot == kClavicleL || slot == kClavicleR) return top_spine();
  if (slot == kUpperArmL || slot == kUpperArmR) {
    const int clavicle = map.joint[slot - 1];
    return clavicle >= 0 ? clavicle : top_spine();
  }
  if (slot == kThighL || slot == kThighR) return map.joint[kPelvis];
  return map.joint[slot - 1];  // forearm, hand, shin, foot, toe: the slot before
}

// Why `map` is not a valid map of `skeleton`, or "" if it is (ValidateJointMap's rules);
// `slot` (if given) receives the slot the problem is about.
std::string MapProblem(const JointMap& map, const Skeleton& skeleton, int* slot = nullptr) {
  int ignored = -1;
  int& at = slot != nullptr ? *slot : ignored;
  at = -1;
  const int n = skeleton.joint_count();
  auto named = [&](int slot) {
    return std::string(kSlotNames[slot]) + " '" + skeleton.joints[map.joint[slot]].name + "'";
  };
  for (int s = 0; s < kSlotCount; ++s) {
    if (map.joint[s] < -1 || map.joint[s] >= n) {
      at = s;
      return std::string("slot ") + kSlotNames[s] + " holds joint index " +
             std::to_string(map.joint[s]) + ", not a joint of the " + std::to_string(n) +
             "-joint skeleton";
    }
  }
  std::string missing;
  for (int s = 0; s < kSlotCount; ++s) {
    if (!IsRequiredSlot(s) || map.joint[s] >= 0) continue;
    if (missing.empty()) at = s;
    missing += (missing.empty() ? "" : ", ") + std::string(kSlotNames[s]);
  }
  if (!missing.empty()) return "no joint for required slot(s) " + missing;
  for (int s = kSpine1 + 1; s < kNeck1; ++s) {
    if (map.joint[s] >= 0 && map.joint[s - 1] < 0) {
      at = s;
      return std::string(kSlotNames[s]) + " is mapped but " + kSlotNames[s - 1] + " is not";
    }
  }
  for (int s = kNeck1 + 1; s < kHead; ++s) {
    if (map.joint[s] >= 0 && map.joint[s - 1] < 0) {
      at = s;
      return std::string(kSlotNames[s]) + " is mapped but " + kSlotNames[s - 1] + " is not";
    }
  }
  for (int a = 0; a < kSlotCount; ++a) {
    for (int b = a + 1; b < kSlotCount; ++b) {
      if (map.joint[a] >= 0 && map.joint[a] == map.joint[b]) {
        at = b;
        return "joint '" + skeleton.joints[map.joint[a]].name + "' fills both " + kSlotNames[a] +
               " and " + kSlotNames[b];
      }
    }
  }
  for (int s = 0; s < kSlotCount; ++s) {
    if (map.joint[s] < 0) continue;
    const int parent = ParentSlotJoint(map, s);
    if (parent < 0) continue;
    if (!IsBelow(skeleton, map.joint[s], parent)) {
      at = s;
      const int parent_slot = map.slot_of(parent);
      return named(s) + " is not below " + named(parent_slot) + " in the hierarchy";
    }
  }
  return "";
}

// ---------------------------------------------------------------------------------------------
// By names

struct NameMatch {
  JointMap map;  // pelvis, head and limbs by name, then the chains
  const Convention* convention = nullptr;
  int required = 0;    // required slots filled
  int filled = 0;      // slots filled by name
  int recognised = 0;  // joints whose base name the convention knows
};

NameMatch MatchConvention(const Convention& c, const std::vector<NameParts>& parts) {
  NameMatch m;
  m.convention = &c;
  const int n = static_cast<int>(parts.size());
  auto find = [&](const std::vector<std::string>& bases, int side) {
    for (const std::string& base : bases) {
      for (int j = 0; j < n; ++j)
        if (parts[j].side == side && parts[j].base == base) return j;
    }
    return -1;
  };
  auto set = [&](int slot, int joint) {
    if (joint < 0 || m.map.slot_of(joint) >= 0) return;
    m.map.joint[slot] = joint;
    m.map.slot_found_by[slot] = "name";
  };
  set(kPelvis, find(c.pelvis, kNoSide));
  set(kHead, find(c.head, kNoSide));
  for (int side : {kLeft, kRight}) {
    for (int limb = 0; limb < kLimbCount; ++limb)
      set(LimbSlot(limb, side), find(c.limb[limb], side));
  }
  for (int s = 0; s < kSlotCount; ++s) {
    if (m.map.joint[s] < 0) continue;
    ++m.filled;
    if (IsRequiredSlot(s)) ++m.required;
  }
  std::set<std::string> known(c.other.begin(), c.other.end());
  known.insert(c.pelvis.begin(), c.pelvis.end());
  known.insert(c.head.begin(), c.head.end());
  for (const auto& list : c.limb) known.insert(list.begin(), list.end());
  for (const NameParts& p : parts) m.recognised += known.count(p.base) ? 1 : 0;
  return m;
}

// The best convention's map: most required slots, then most slots, then most joints known.
NameMatch MatchByNames(const Skeleton& skeleton) {
  std::vector<NameParts> parts;
  bool name_space = false;
  for (const Joint& joint : skeleton.joints) {
    parts.push_back(SplitJointName(joint.name));
    name_space = name_space || !parts.back().name_space.empty();
  }
  NameMatch best;
  for (const Convention& c : Conventions()) {
    NameMatch m = MatchConvention(c, parts);
    if (std::tie(m.required, m.filled, m.recognised) >
        std::tie(best.required, best.filled, best.recognised)) {
      best = m;
    }
  }
  if (best.convention == nullptr) return best;
  // Where the pelvis has no name of its own (Rigify's "spine" is also a spine name), it is the
  // joint the legs and the head part at.
  if (best.map.joint[kPelvis] < 0 && best.map.joint[kThighL] >= 0 && best.map.joint[kThighR] >= 0 &&
      best.map.joint[kHead] >= 0) {
    const int pelvis = CommonAncestor(
        skeleton, {best.map.joint[kThighL], best.map.joint[kThighR], best.map.joint[kHead]});
    if (pelvis >= 0 && best.map.slot_of(pelvis) < 0) {
      best.map.joint[kPelvis] = pelvis;
      best.map.slot_found_by[kPelvis] = "hierarchy";
    }
  }
  FillChains(skeleton, best.map);
  std::string label = best.convention->name;
  if (label == std::string("MotionBuilder") && name_space) label = "Mixamo";
  best.map.found_by = "names (" + label + ")";
  return best;
}

// ---------------------------------------------------------------------------------------------
// By the hierarchy (and the geometry of one frame)

// Subtrees this tall or taller are limbs, a spine or a head; shorter ones (twist and share
// bones, a pelvis.L, a toe's children) are side branches a chain runs past.
constexpr int kMajorHeight = 3;

struct Shape {
  const Skeleton& skeleton;
  Tree tree;
  std::vector<int> height;               // joints on the longest path down, the joint included
  std::vector<Vec3> position;            // world, at the frame looked at
  std::vector<std::optional<Vec3>> end;  // world End Site, where the joint has one
  Vec3 up = Vec3(0.0, 1.0, 0.0);

  Shape(const Motion& motion, int frame) : skeleton(motion.skeleton), tree(motion.skeleton) {
    const int n = skeleton.joint_count();
    height.assign(n, 1);
    for (int j = n - 1; j >= 0; --j) {
      const int p = skeleton.joints[j].parent;
      if (p >= 0) height[p] = std::max(height[p], height[j] + 1);
    }
    const GlobalPose pose = GlobalPoseOf(motion, frame);
    position = pose.position;
    for (int j = 0; j < n; ++j) {
      const Joint& joint = skeleton.joints[j];
      end.push_back(joint.end_site
                        ? std::optional<Vec3>(pose.position[j] + pose.rotation[j] * *joint.end_site)
                        : std::nullopt);
    }
  }

  bool IsMajor(int joint) const { return height[joint] >= kMajorHeight; }
  // The children a chain follows: the major ones; without any, the tallest where it is the
  // only one that tall (a foot's toe beside a share bone), else all of them.
  std::vector<int> MainChildren(int joint) const {
    std::vector<int> major;
    int tallest = -1;
    int tallest_count = 0;
    for (int c : tree.children[joint]) {
      if (IsMajor(c)) major.push_back(c);
      if (tallest < 0 || height[c] > height[tallest]) {
        tallest = c;
        tallest_count = 1;
      } else if (height[c] == height[tallest]) {
        ++tallest_count;
      }
    }
    if (!major.empty()) return major;
    if (tallest_count == 1) return {tallest};
    return tree.children[joint];
  }
  // From `first` down while there is one child (side branches ignored: a thigh with a twist
  // bone continues to the shin), to a leaf or a joint where two or more branches part.
  std::vector<int> Chain(int first) const {
    std::vector<int> chain = {first};
    for (;;) {
      const std::vector<int> next = MainChildren(chain.back());
      if (next.size() != 1) break;
      chain.push_back(next[0]);
    }
    return chain;
  }
  bool IsLeaf(int joint) const { return tree.children[joint].empty(); }
  // Bone lengths along a chain; the last one to the End Site of a leaf (none past a branch).
  std::vector<double> Bones(const std::vector<int>& chain) const {
    std::vector<double> bones;
    for (size_t i = 0; i + 1 < chain.size(); ++i)
      bones.push_back((position[chain[i + 1]] - position[chain[i]]).norm());
    if (IsLeaf(chain.back()) && end[chain.back()])
      bones.push_back((*end[chain.back()] - position[chain.back()]).norm());
    return bones;
  }
  // A leg: 3+ joints whose far end lies lower than its start by 40 % of the chain's length
  // (a standing or walking leg drops 70-90 %, a sitting one about half, a level chain 0).
  bool IsLeg(const std::vector<int>& chain) const {
    if (chain.size() < 3) return false;
    double length = 0;
    for (double b : Bones(chain)) length += b;
    const Vec3 far =
        IsLeaf(chain.back()) && end[chain.back()] ? *end[chain.back()] : position[chain.back()];
    return length > 0 && (position[chain.front()] - far).dot(up) > 0.4 * length;
  }
  // The two chains that mirror each other best (same joint count, closest bone lengths).
  bool MirrorPair(const std::vector<std::vector<int>>& chains, int* a, int* b) const {
    double best = std::numeric_limits<double>::infinity();
    for (size_t i = 0; i < chains.size(); ++i) {
      for (size_t k = i + 1; k < chains.size(); ++k) {
        const std::vector<double> bi = Bones(chains[i]);
        const std::vector<double> bk = Bones(chains[k]);
        double cost = 1e6 * std::abs(static_cast<double>(chains[i].size()) -
                                     static_cast<double>(chains[k].size()));
        for (size_t m = 0; m < std::min(bi.size(), bk.size()); ++m) cost += std::abs(bi[m] - bk[m]);
        if (cost < best) {
          best = cost;
          *a = static_cast<int>(i);
          *b = static_cast<int>(k);
        }
      }
    }
    return best < std::numeric_limits<double>::infinity();
  }
  Vec3 Horizontal(const Vec3& v) const { return v - v.dot(up) * up; }
  std::string Name(int joint) const { return skeleton.joints[joint].name; }
};

struct Limbs {
  std::array<int, kLimbCount> joint;
  Limbs() { joint.fill(-1); }
};

// Thigh, shin, foot, toe of a leg chain: thigh and shin are its two longest consecutive bones
// (so a CMU LHipJoint above them stays unmapped); the foot follows the shin.
Limbs LegOf(const Shape& shape, const std::vector<int>& chain) {
  const std::vector<double> bones = shape.Bones(chain);
  int i = 0;
  for (int k = 1; k + 2 < static_cast<int>(chain.size()); ++k)
    if (bones[k] + bones[k + 1] > bones[i] + bones[i + 1]) i = k;
  Limbs leg;
  leg.joint[kThigh] = chain[i];
  leg.joint[kShin] = chain[i + 1];
  leg.joint[kFoot] = chain[i + 2];
  if (i + 3 < static_cast<int>(chain.size())) leg.joint[kToe] = chain[i + 3];
  return leg;
}

// Clavicle, upper arm, forearm, hand of an arm chain, from its start: four or more joints are
// clavicle, upper arm, forearm, hand (ASF's lhand after lwrist stays unmapped); three are upper
// arm, forearm, hand, unless the last is a leaf whose End Site bone is as long as a forearm
// (the Blender metarig's shoulder, upper_arm, forearm). By length alone CMU's long clavicles
// would pass for upper arms.
Limbs ArmOf(const Shape& shape, const std::vector<int>& chain) {
  Limbs arm;
  const std::vector<double> bones = shape.Bones(chain);
  const bool ends_in_forearm = chain.size() == 3 && bones.size() == 3 && bones[2] > 0.6 * bones[1];
  const int first = chain.size() >= 4 || ends_in_forearm ? 1 : 0;
  if (first == 1) arm.joint[kClavicle] = chain[0];
  arm.joint[kUpperArm] = chain[first];
  arm.joint[kForearm] = chain[first + 1];
  if (first + 2 < static_cast<int>(chain.size())) arm.joint[kHand] = chain[first + 2];
  return arm;
}

// The leg chains below `p`: chains from its children that go down, and the two below a child
// where the legs part (Character Creator's CC_Base_Pelvis below CC_Base_Hip). `others` gets
// the children that lead elsewhere.
std::vector<std::vector<int>> LegsBelow(const Shape& shape, int p, std::vector<int>* others) {
  std::vector<std::vector<int>> legs;
  for (int c : shape.MainChildren(p)) {
    const std::vector<int> chain = shape.Chain(c);
    if (shape.IsLeg(chain)) {
      legs.push_back(chain);
      continue;
    }
    const std::vector<int> parts = shape.MainChildren(chain.back());
    std::vector<std::vector<int>> split;
    for (int s : parts)
      if (shape.IsLeg(shape.Chain(s))) split.push_back(shape.Chain(s));
    if (shape.tree.children[chain.back()].size() == 2 && split.size() == 2) {
      legs.insert(legs.end(), split.begin(), split.end());
    } else {
      others->push_back(c);
    }
  }
  return legs;
}

// The map from the hierarchy alone, or false with why not (see FindJointMap in the header).
bool MapByHierarchyWithUp(const Motion& motion, int frame, const Vec3& up, JointMap* out,
                          std::string* problem) {
  Shape shape(motion, frame);
  shape.up = up;
  const Skeleton& skeleton = motion.skeleton;
  const int n = skeleton.joint_count();
  std::vector<std::string> one_leg;   // joints with a single leg chain below
  std::vector<std::string> rejected;  // pelvis candidates and why
  for (int p = 0; p < n; ++p) {
    std::vector<int> others;
    std::vector<std::vector<int>> legs = LegsBelow(shape, p, &others);
    if (legs.size() == 1) one_leg.push_back(shape.Name(p));
    if (legs.size() < 2) continue;
    int la = 0;
    int lb = 1;
    shape.MirrorPair(legs, &la, &lb);
    std::string why = "no chest with two arms and a head above it";
    for (int s : others) {
      // The chest: where the spine's chain ends, all its children counted (a neck with just
      // a head is a minor branch).
      const int chest = shape.Chain(s).back();
      const std::vector<int>& branches = shape.tree.children[chest];
      if (branches.size() < 3) continue;
      std::vector<std::vector<int>> arms;
      for (int c : branches) {
        std::vector<int> chain = shape.Chain(c);
        if (chain.size() >= 3) arms.push_back(chain);
      }
      int aa = 0;
      int ab = 1;
      if (arms.size() < 2 || !shape.MirrorPair(arms, &aa, &ab)) continue;
      int neck = -1;
      for (int c : branches) {
        if (c == arms[aa][0] || c == arms[ab][0]) continue;
        if (neck < 0 || shape.tree.size[c] > shape.tree.size[neck]) neck = c;
      }
      if (neck < 0) continue;
      const Vec3 spine = shape.position[chest] - shape.position[p];
      if (!(spine.dot(up) > 0.866 * spine.norm())) {
        why = "its spine to " + shape.Name(chest) + " does not rise (a quadruped?)";
        continue;
      }
      Limbs leg[2] = {LegOf(shape, legs[la]), LegOf(shape, legs[lb])};
      Limbs arm[2] = {ArmOf(shape, arms[aa]), ArmOf(shape, arms[ab])};
      // Forward: where the feet point (foot to toe, else to the foot's End Site), else the
      // knees' bend; left = up x forward.
      Vec3 forward = Vec3::Zero();
      double leg_length = 0;
      for (const Limbs& l : leg) {
        const int foot = l.joint[kFoot];
        leg_length += (shape.position[l.joint[kShin]] - shape.position[l.joint[kThigh]]).norm();
        if (l.joint[kToe] >= 0) {
          forward += shape.Horizontal(shape.position[l.joint[kToe]] - shape.position[foot]);
        } else if (shape.IsLeaf(foot) && shape.end[foot]) {
          forward += shape.Horizontal(*shape.end[foot] - shape.position[foot]);
        }
      }
      if (forward.norm() < 0.05 * leg_length) {
        forward = Vec3::Zero();
        for (const Limbs& l : leg) {
          const Vec3 mid = 0.5 * (shape.position[l.joint[kThigh]] + shape.position[l.joint[kFoot]]);
          forward += shape.Horizontal(shape.position[l.joint[kShin]] - mid);
        }
      }
      if (forward.norm() < 0.05 * leg_length) {
        why = "cannot tell its left from its right (no feet or knees pointing forward)";
        continue;
      }
      const Vec3 left = up.cross(forward.normalized());
      auto left_first = [&](int a, int b) {
        return (shape.position[a] - shape.position[b]).dot(left) >= 0;
      };
      if (!left_first(leg[0].joint[kThigh], leg[1].joint[kThigh])) std::swap(leg[0], leg[1]);
      if (!left_first(arm[0].joint[kUpperArm], arm[1].joint[kUpperArm])) std::swap(arm[0], arm[1]);
      JointMap map;
      map.joint[kPelvis] = p;
      // The head ends the neck's chain of single children (the face and eyes part there); a
      // child at the head's own place is a helper (Character Creator's CC_Base_FacialBone).
      int head = neck;
      while (shape.tree.children[head].size() == 1) {
        const int next = shape.tree.children[head][0];
        if ((shape.position[next] - shape.position[head]).norm() < 0.01 * leg_length) break;
        head = next;
      }
      map.joint[kHead] = head;
      for (int side : {kLeft, kRight}) {
        const int k = side == kLeft ? 0 : 1;
        for (int limb = 0; limb < kLimbCount; ++limb)
          map.joint[LimbSlot(limb, side)] = limb <= kHand ? arm[k].joint[limb] : leg[k].joint[limb];
      }
      for (int slot = 0; slot < kSlotCount; ++slot)
        if (map.joint[slot] >= 0) map.slot_found_by[slot] = "hierarchy";
      FillChains(skeleton, map);
      map.found_by = "hierarchy";
      const std::string bad = MapProblem(map, skeleton);
      if (!bad.empty()) {
        why = bad;
        continue;
      }
      *out = map;
      return true;
    }
    rejected.push_back(shape.Name(p) + ": " + why);
  }
  if (rejected.empty()) {
    std::string found;
    for (const std::string& name : one_leg) found += (found.empty() ? "" : ", ") + name;
    *problem =
        "no two leg chains (3+ joints going down at frame 0) below a pelvis (joints with "
        "one such chain below them: " +
        (found.empty() ? std::string("none") : found) + ")";
  } else {
    std::string list;
    for (const std::string& r : rejected) list += (list.empty() ? "" : "; ") + r;
    *problem =
        "no pelvis with two legs and a spine rising to a chest with two arms and a head "
        "(joints with two leg chains below them: " +
        list + ")";
  }
  return false;
}

// Up is +Y (BVH's convention and silk's), the pose frame 0's; where that shows no humanoid
// (a runner's raised leg, a crouch), 8 more frames spread over the clip are tried, then the
// same with +Z up (some exporters write Z-up clips). The first try's problem is reported.
bool MapByHierarchy(const Motion& motion, JointMap* out, std::string* problem) {
  if (motion.frame_count <= 0) {
    *problem = "the motion has no frames to see its shape in";
    return false;
  }
  std::vector<int> frames = {0};
  for (int k = 1; k <= 8; ++k) {
    const int f = static_cast<int>(static_cast<int64_t>(motion.frame_count - 1) * k / 8);
    if (f != frames.back()) frames.push_back(f);
  }
  for (bool z_up : {false, true}) {
    const Vec3 up = z_up ? Vec3(0.0, 0.0, 1.0) : Vec3(0.0, 1.0, 0.0);
    for (int frame : frames) {
      std::string why;
      if (MapByHierarchyWithUp(motion, frame, up, out, &why)) {
        std::string how;
        if (z_up) how = "Z up";
        if (frame != 0)
          how += (how.empty() ? "" : ", ") + std::string("frame ") + std::to_string(frame);
        if (!how.empty()) out->found_by += " (" + how + ")";
        return true;
      }
      if (!z_up && frame == 0) *problem = why;
    }
  }
  return false;
}

// Names first; the hierarchy fills the slots names leave empty (or replaces a name map that
// does not hold together). Returns false with `problem` where neither gives a valid map.
bool AutoMap(const Motion& motion, JointMap* out, std::string* problem) {
  const Skeleton& skeleton = motion.skeleton;
  const NameMatch names = MatchByNames(skeleton);
  std::string name_problem;
  if (names.convention != nullptr && names.filled > 0) {
    name_problem = MapProblem(names.map, skeleton);
    if (name_problem.empty()) {
      *out = names.map;
      return true;
    }
  }
  JointMap hierarchy;
  std::string hierarchy_problem;
  if (MapByHierarchy(motion, &hierarchy, &hierarchy_problem)) {
    if (names.filled > 0) {
      JointMap merged = names.map;
      for (int s = 0; s < kSlotCount; ++s) {
        const int j = hierarchy.joint[s];
        if (merged.joint[s] < 0 && j >= 0 && merged.slot_of(j) < 0) {
          merged.joint[s] = j;
          merged.slot_found_by[s] = "hierarchy";
        }
      }
      FillChains(skeleton, merged);
      merged.found_by = names.map.found_by + " and hierarchy";
      if (MapProblem(merged, skeleton).empty()) {
        *out = merged;
        return true;
      }
    }
    *out = hierarchy;
    return true;
  }
  if (names.filled > 0) {
    *problem = std::string("not a humanoid rig: by names (best match ") + names.convention->name +
               ", " + std::to_string(names.filled) + " slots): " + name_problem +
               "; by the hierarchy: " + hierarchy_problem;
  } else {
    *problem = "not a humanoid rig: " + hierarchy_problem;
  }
  return false;
}

// A map file's line split into fields: runs of non-blanks or "double-quoted text"; '#' outside
// quotes ends the line. Returns false (with `error`) for an unterminated quote.
bool SplitFields(const std::string& line, std::vector<std::string>* fields, std::string* error) {
  size_t i = 0;
  while (i < line.size()) {
    const char c = line[i];
    if (c == ' ' || c == '\t' || c == '\r') {
      ++i;
    } else if (c == '#') {
      break;
    } else if (c == '"') {
      const size_t close = line.find('"', i + 1);
      if (close == std::string::npos) {
        *error = "unterminated \" (a joint name with spaces goes in double quotes)";
        return false;
      }
      fields->push_back(line.substr(i + 1, close - i - 1));
      i = close + 1;
    } else {
      size_t e = i;
      while (e < line.size() && line[e] != ' ' && line[e] != '\t' && line[e] != '\r' &&
             line[e] != '#')
        ++e;
      fields->push_back(line.substr(i, e - i));
      i = e;
    }
  }
  return true;
}

}  // namespace

const char* SlotName(int slot) { return slot >= 0 && slot < kSlotCount ? kSlotNames[slot] : "?"; }

int ParseSlotName(const std::string& name) {
  const std::string lower = Lower(name);
  if (lower == "spine") return kSpine1;
  if (lower == "neck") return kNeck1;
  for (int s = 0; s < kSlotCount; ++s)
    if (lower == kSlotNames[s]) return s;
  return -1;
}

bool IsRequiredSlot(int slot) {
  switch (slot) {
    case kPelvis:
    case kHead:
    case kUpperArmL:
    case kForearmL:
    case kUpperArmR:
    case kForearmR:
    case kThighL:
    case kShinL:
    case kFootL:
    case kThighR:
    case kShinR:
    case kFootR:
      return true;
    default:
      return false;
  }
}

int JointMap::spine_count() const {
  int count = 0;
  while (count < kMaxSpineSlots && joint[kSpine1 + count] >= 0) ++count;
  return count;
}

int JointMap::neck_count() const {
  int count = 0;
  while (count < kMaxNeckSlots && joint[kNeck1 + count] >= 0) ++count;
  return count;
}

int JointMap::slot_of(int joint_index) const {
  if (joint_index < 0) return -1;
  for (int s = 0; s < kSlotCount; ++s)
    if (joint[s] == joint_index) return s;
  return -1;
}

std::vector<int> JointMap::unmapped(const Skeleton& skeleton) const {
  std::vector<int> out;
  for (int j = 0; j < skeleton.joint_count(); ++j)
    if (slot_of(j) < 0) out.push_back(j);
  return out;
}

JointMap FindJointMap(const Motion& motion) {
  JointMap map;
  std::string problem;
  if (!AutoMap(motion, &map, &problem)) throw Error(problem);
  return map;
}

JointMap ReadJointMapFile(const std::string& path, const Motion& motion) {
  const Skeleton& skeleton = motion.skeleton;
  const std::string text = ReadWholeFile(path);
  struct Entry {
    int joint;  // -1: "- slot", the slot stays empty
    int slot;
    int line;
  };
  std::vector<Entry> entries;
  std::map<int, int> slot_line;   // slot -> line that gave it
  std::map<int, int> joint_line;  // joint -> line that gave it
  int line_number = 0;
  size_t start = 0;
  while (start <= text.size()) {
    size_t stop = text.find('\n', start);
    if (stop == std::string::npos) stop = text.size();
    const std::string line = text.substr(start, stop - start);
    start = stop + 1;
    ++line_number;
    const std::string where = path + ":" + std::to_string(line_number) + ": ";
    std::vector<std::string> fields;
    std::string error;
    if (!SplitFields(line, &fields, &error)) throw Error(where + error);
    if (fields.empty()) {
      if (stop == text.size()) break;
      continue;
    }
    if (fields.size() != 2) {
      throw Error(where + "expected `rig_joint slot`, found " + std::to_string(fields.size()) +
                  " field(s)");
    }
    const int slot = ParseSlotName(fields[1]);
    if (slot < 0) {
      throw Error(where + "unknown slot '" + fields[1] +
                  "' (pelvis, spine1..spine6, neck1..neck3, head, clavicle_l, upper_arm_l, "
                  "forearm_l, hand_l, thigh_l, shin_l, foot_l, toe_l, the same with _r)");
    }
    const int joint = fields[0] == "-" ? -1 : skeleton.find(fields[0]);
    if (fields[0] != "-" && joint < 0) {
      throw Error(where + "no joint '" + fields[0] + "' in the skeleton (" +
                  std::to_string(skeleton.joint_count()) + " joints; names are case-sensitive)");
    }
    if (slot_line.count(slot)) {
      throw Error(where + "slot " + kSlotNames[slot] + " given twice (also on line " +
                  std::to_string(slot_line[slot]) + ")");
    }
    if (joint >= 0 && joint_line.count(joint)) {
      throw Error(where + "joint '" + fields[0] + "' given twice (also on line " +
                  std::to_string(joint_line[joint]) + ")");
    }
    slot_line[slot] = line_number;
    if (joint >= 0) joint_line[joint] = line_number;
    entries.push_back({joint, slot, line_number});
    if (stop == text.size()) break;
  }
  // The automatic map (by names, else the hierarchy, else as much as names give) underneath.
  JointMap map;
  std::string problem;
  if (!AutoMap(motion, &map, &problem)) {
    NameMatch names = MatchByNames(skeleton);
    map = names.map;
  }
  const std::string auto_found_by = map.found_by;
  auto named_by_file = [&](int first, int count) {
    for (int s = first; s < first + count; ++s)
      if (slot_line.count(s)) return true;
    return false;
  };
  const bool file_spine = named_by_file(kSpine1, kMaxSpineSlots);
  const bool file_neck = named_by_file(kNeck1, kMaxNeckSlots);
  for (int s = kSpine1; s < kHead; ++s) {  // a chain the file names is the file's alone
    if ((s < kNeck1 ? file_spine : file_neck) && !slot_line.count(s)) {
      map.joint[s] = -1;
      map.slot_found_by[s].clear();
    }
  }
  for (const Entry& e : entries) {
    if (e.joint >= 0) {
      const int previous = map.slot_of(e.joint);
      if (previous >= 0) {
        map.joint[previous] = -1;
        map.slot_found_by[previous].clear();
      }
    }
    map.joint[e.slot] = e.joint;
    map.slot_found_by[e.slot] = e.joint >= 0 ? "file line " + std::to_string(e.line) : "";
  }
  if (!file_spine && !file_neck) {  // the chains follow the file's pelvis, head and arms
    FillChains(skeleton, map);
  }
  const std::string base = path.substr(path.find_last_of('/') + 1);
  bool from_auto = false;
  for (int s = 0; s < kSlotCount; ++s) {
    if (map.joint[s] >= 0 && !slot_line.count(s)) from_auto = true;
  }
  map.found_by =
      "file " + base +
      (from_auto && !auto_found_by.empty() ? ", the rest by " + auto_found_by : std::string());
  int slot = -1;
  const std::string bad = MapProblem(map, skeleton, &slot);
  if (!bad.empty()) {
    const std::string line =
        slot >= 0 && slot_line.count(slot) ? ":" + std::to_string(slot_line[slot]) : std::string();
    throw Error(path + line + ": joint map: " + bad);
  }
  return map;
}

void ValidateJointMap(const JointMap& map, const Skeleton& skeleton, const std::string& where) {
  const std::string problem = MapProblem(map, skeleton);
  if (!problem.empty()) throw Error(where + ": joint map: " + problem);
}

}  // namespace silk
