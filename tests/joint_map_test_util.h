#pragma once

// What the joint-map tests of both tiers compare maps by.

#include <string>

#include "dataio/joint_map.h"
#include "dataio/skeleton.h"

namespace silk::test {

// "slot=joint" for every filled slot, in slot order: one string to compare a whole map.
inline std::string Describe(const JointMap& map, const Skeleton& skeleton) {
  std::string out;
  for (int s = 0; s < kSlotCount; ++s) {
    if (map.joint[s] < 0) continue;
    if (!out.empty()) out += ' ';
    out += std::string(SlotName(s)) + "=" + skeleton.joints[map.joint[s]].name;
  }
  return out;
}

// The unmapped joints' names, in joint order.
inline std::string UnmappedNames(const JointMap& map, const Skeleton& skeleton) {
  std::string out;
  for (int j : map.unmapped(skeleton)) out += (out.empty() ? "" : " ") + skeleton.joints[j].name;
  return out;
}

}  // namespace silk::test
