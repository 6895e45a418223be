#include "lib/windows/contacts.h"

#include <algorithm>
#include <cmath>

#include "dataio/features.h"
#include "dataio/ik.h"
#include "lib/util/error.h"
#include "lib/util/text.h"

namespace silk {

std::vector<int> FindFootJoints(const Skeleton& skeleton) {
  std::vector<int> feet;
  for (const IkChain& chain : FindIkChains(skeleton, IkMode::kLegs)) feet.push_back(chain.end);
  std::sort(feet.begin(), feet.end());
  return feet;
}

std::vector<int> ParseFootJoints(const Skeleton& skeleton, const std::string& names) {
  std::vector<int> feet;
  for (const std::string& name : SplitCommas(names)) {
    if (name.empty()) continue;
    int found = -1;
    for (int j = 0; j < skeleton.joint_count(); ++j)
      if (skeleton.joints[j].name == name) found = j;
    if (found < 0) throw Error("--feet: the skeleton has no joint '" + name + "'");
    if (std::find(feet.begin(), feet.end(), found) == feet.end()) feet.push_back(found);
  }
  if (feet.empty()) throw Error("--feet: no joint named (expected e.g. --feet LeftFoot,RightFoot)");
  std::sort(feet.begin(), feet.end());
  return feet;
}

Vec3 WorldJointPosition(const double* pose, int joints, int joint) {
  if (joint < 0 || joint >= joints) throw Error("joint " + std::to_string(joint) + " out of range");
  const double* p = pose + PosePositionOffset() + 3 * joint;
  return GroundFrame::OfPose(pose).ToWorld(Vec3(p[0], p[1], p[2]));
}

std::vector<char> DetectContacts(const std::vector<Vec3>& positions,
                                 const ContactThresholds& thresholds) {
  const size_t n = positions.size();
  std::vector<char> contact(n, 0);
  for (size_t t = 0; t < n; ++t) {
    double speed = 0;
    if (n > 1) {
      const Vec3& a = positions[t == 0 ? 0 : t - 1];
      const Vec3& b = positions[t == 0 ? 1 : t];
      speed = std::hypot(b.x() - a.x(), b.z() - a.z());
    }
    contact[t] = positions[t].y() < thresholds.height && speed < thresholds.speed;
  }
  return contact;
}

}  // namespace silk
