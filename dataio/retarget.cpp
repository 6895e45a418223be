#include "dataio/retarget.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "dataio/reconstruct.h"
#include "dataio/rotation.h"
#include "lib/util/error.h"

namespace silk {

namespace {

int SideSlot(int left_slot, bool right) {
  return right ? left_slot + (kClavicleR - kClavicleL) : left_slot;
}
int LegSlot(int left_slot, bool right) { return right ? left_slot + (kThighR - kThighL) : left_slot; }
bool IsSpine(int slot) { return slot >= kSpine1 && slot < kSpine1 + kMaxSpineSlots; }
bool IsNeck(int slot) { return slot >= kNeck1 && slot < kNeck1 + kMaxNeckSlots; }
bool IsRightSide(int slot) {
  return (slot >= kClavicleR && slot <= kHandR) || (slot >= kThighR && slot <= kToeR);
}

// The slot a slot's bone runs to: the next joint of its limb or chain; -1 for the pelvis, the
// head, the hands and the toes (or a foot without a toe).
int NextSlot(const JointMap& map, int slot) {
  auto filled = [&](int s) { return map.joint[s] >= 0; };
  auto chain_end_after_spine = [&]() { return filled(kNeck1) ? kNeck1 : kHead; };
  if (IsSpine(slot)) {
    const int next = slot + 1;
    return IsSpine(next) && filled(next) ? next : chain_end_after_spine();
  }
  if (IsNeck(slot)) {
    const int next = slot + 1;
    return IsNeck(next) && filled(next) ? next : kHead;
  }
  switch (slot) {
    case kClavicleL: case kClavicleR: case kUpperArmL: case kUpperArmR:
    case kForearmL: case kForearmR: case kThighL: case kThighR: case kShinL: case kShinR:
    case kFootL: case kFootR:
      return filled(slot + 1) ? slot + 1 : -1;
    default:
      return -1;
  }
}

// The slot whose bone runs to `slot` (NextSlot's inverse): the forearm for the hand, the foot
// for the toe, the last neck or spine joint for the head; -1 for the pelvis.
int PreviousSlot(const JointMap& map, int slot) {
  for (int s = 0; s < kSlotCount; ++s)
    if (map.joint[s] >= 0 && NextSlot(map, s) == slot) return s;
  return slot == kHead ? kPelvis : -1;
}

Quat MeanRotation(const std::vector<Mat3>& rotations) {
  Eigen::Vector4d sum = Eigen::Vector4d::Zero();
  Quat first = MatrixToQuat(rotations.front());
  for (const Mat3& r : rotations) {
    Quat q = MatrixToQuat(r);
    if (q.dot(first) < 0) q.coeffs() = -q.coeffs();
    sum += q.coeffs();
  }
  Quat mean;
  mean.coeffs() = sum.normalized();
  return mean;
}

// The vector from joint `from` to its descendant `to` in from's local frame, through the
// neutral local transforms of the joints between them.
Vec3 LocalVectorToDescendant(const Skeleton& skeleton, const std::vector<Mat3>& rotation,
                             const std::vector<Vec3>& translation, int from, int to) {
  Vec3 v = translation[to];
  for (int c = skeleton.joints[to].parent; c != from; c = skeleton.joints[c].parent) {
    if (c < 0) return Vec3::Zero();  // not a descendant (ValidateJointMap prevents it)
    v = rotation[c] * v + translation[c];
  }
  return v;
}

bool HasRotationChannel(const Joint& joint) {
  for (const Channel& c : joint.channels)
    if (c.is_rotation) return true;
  return false;
}

bool HasPositionChannel(const Joint& joint) {
  for (const Channel& c : joint.channels)
    if (!c.is_rotation) return true;
  return false;
}

Vec3 Unit(const Vec3& v) {
  const double n = v.norm();
  return n > 0 ? Vec3(v / n) : Vec3::Zero();
}

// The smallest rotation turning G's bone `local` onto the world direction `direction`.
Mat3 SwungTowards(const Mat3& g, const Vec3& local, const Vec3& direction) {
  const Vec3 now = g * local;
  if (now.norm() < 1e-12 || direction.norm() < 1e-12) return g;
  return Quat::FromTwoVectors(now, direction).toRotationMatrix() * g;
}

}  // namespace

namespace {

// ProfileOfPoses with the local translations of the joints (their offsets, or a frame's
// position channels).
RigProfile Profile(const Skeleton& skeleton, const JointMap& map,
                   const std::vector<GlobalPose>& poses, const std::vector<Vec3>& translations) {
  if (poses.empty()) throw Error("retarget: no pose to profile the rig from");
  const int joints = skeleton.joint_count();
  RigProfile profile;
  profile.skeleton = skeleton;
  profile.map = map;
  profile.anatomical.assign(joints, Mat3::Identity());
  profile.neutral_rotation.assign(joints, Mat3::Identity());
  profile.neutral_translation.resize(joints);
  profile.bone.assign(joints, Vec3::Zero());
  for (int j = 0; j < joints; ++j) {
    const int p = skeleton.joints[j].parent;
    std::vector<Mat3> locals;
    locals.reserve(poses.size());
    for (const GlobalPose& pose : poses)
      locals.push_back(p < 0 ? pose.rotation[j] : Mat3(pose.rotation[p].transpose() * pose.rotation[j]));
    profile.neutral_rotation[j] = QuatToMatrix(MeanRotation(locals));
  }
  profile.neutral_translation = translations;
  auto joint = [&](int slot) { return map.joint[slot]; };
  for (int s = 0; s < kSlotCount; ++s) {
    const int next = NextSlot(map, s);
    if (joint(s) >= 0 && next >= 0 && joint(next) >= 0)
      profile.bone[joint(s)] = LocalVectorToDescendant(
          skeleton, profile.neutral_rotation, profile.neutral_translation, joint(s), joint(next));
  }
  auto bone_length = [&](int slot) { return profile.bone[joint(slot)].norm(); };
  profile.leg_length = 0.5 * (bone_length(kThighL) + bone_length(kShinL) + bone_length(kThighR) +
                              bone_length(kShinR));

  // The direction along the bone of a slot without a next slot: its End Site, else the mean of
  // its children's offsets, else its parent's bone carried into its frame.
  // The direction along the bone of a slot without a next slot. The head, hands and toes, which
  // have none on any rig: their previous slot's bone carried into their frame through the
  // neutral rotations, the same on every rig whatever its End Sites say (Blender's importer,
  // for one, gives zero-length End Sites a tail of its own). A foot without a toe: its End
  // Site or children, which point where a toe would. Else the previous slot's bone.
  const auto carried_from_previous = [&](int s) -> Vec3 {
    const int j = joint(s);
    const int previous = PreviousSlot(map, s);
    if (previous >= 0 && joint(previous) >= 0 && profile.bone[joint(previous)].norm() > 0) {
      Mat3 down = Mat3::Identity();  // previous slot's frame -> this joint's
      bool below = false;
      for (int c = j; c >= 0; c = skeleton.joints[c].parent) {
        if (c == joint(previous)) {
          below = true;
          break;
        }
        down = profile.neutral_rotation[c] * down;
      }
      if (below) return Unit(down.transpose() * profile.bone[joint(previous)]);
    }
    return Vec3::Zero();
  };
  auto primary_of = [&](int s) -> Vec3 {
    const int j = joint(s);
    if (profile.bone[j].norm() > 0) return Unit(profile.bone[j]);
    const bool end_slot = s == kHead || s == kHandL || s == kHandR || s == kToeL || s == kToeR;
    if (end_slot) {
      const Vec3 carried = carried_from_previous(s);
      if (carried.norm() > 0) return carried;
    }
    const Joint& jt = skeleton.joints[j];
    if (jt.end_site && jt.end_site->norm() > 0) return Unit(*jt.end_site);
    Vec3 sum = Vec3::Zero();
    for (int c : skeleton.children(j)) sum += skeleton.joints[c].offset;
    if (sum.norm() > 0) return Unit(sum);
    const Vec3 carried = carried_from_previous(s);
    return carried.norm() > 0 ? carried : Vec3::UnitX();
  };

  // The lateral axis of each slot, summed in the joint's frame over the poses: hinges weighted
  // by how far the limb bends (a straight limb says nothing of its hinge), the body's left and
  // up as unit vectors.
  std::vector<Vec3> hinge_sum(kSlotCount, Vec3::Zero()), body_sum(kSlotCount, Vec3::Zero());
  std::vector<double> hinge_weight(kSlotCount, 0.0);
  const int spines = map.spine_count();
  for (const GlobalPose& pose : poses) {
    auto at = [&](int slot) { return pose.position[joint(slot)]; };
    const Vec3 lower_left = Unit(at(kThighL) - at(kThighR));
    const Vec3 upper_left = Unit(at(kUpperArmL) - at(kUpperArmR));
    const int top = spines > 0 ? kSpine1 + spines - 1 : kPelvis;
    const Vec3 chest_up = Unit(at(map.joint[kNeck1] >= 0 ? kNeck1 : kHead) - at(top));
    Vec3 knee[2], elbow[2];
    double knee_bend[2], elbow_bend[2];
    for (int side = 0; side < 2; ++side) {
      const bool right = side == 1;
      const Vec3 thigh = at(LegSlot(kShinL, right)) - at(LegSlot(kThighL, right));
      const Vec3 shin = at(LegSlot(kFootL, right)) - at(LegSlot(kShinL, right));
      knee[side] = thigh.cross(shin);
      knee_bend[side] = thigh.norm() * shin.norm();
      // A rig without hands (Blender's metarig) says nothing of its elbows' hinge.
      const Vec3 upper = at(SideSlot(kForearmL, right)) - at(SideSlot(kUpperArmL, right));
      const Vec3 fore = joint(SideSlot(kHandL, right)) >= 0
                            ? Vec3(at(SideSlot(kHandL, right)) - at(SideSlot(kForearmL, right)))
                            : Vec3::Zero();
      elbow[side] = upper.cross(fore);
      elbow_bend[side] = upper.norm() * fore.norm();
    }
    for (int s = 0; s < kSlotCount; ++s) {
      const int j = joint(s);
      if (j < 0 || s == kPelvis) continue;
      const Mat3 to_local = pose.rotation[j].transpose();
      const int side = IsRightSide(s) ? 1 : 0;
      Vec3 body;
      if (IsSpine(s)) {
        const double u = static_cast<double>(s - kSpine1 + 1) / spines;
        body = Unit((1 - u) * lower_left + u * upper_left);
      } else if (s == kClavicleL || s == kClavicleR) {
        body = chest_up;
      } else if ((s >= kThighL && s <= kToeL) || (s >= kThighR && s <= kToeR)) {
        body = lower_left;
        hinge_sum[s] += to_local * knee[side];
        hinge_weight[s] += knee_bend[side];
      } else if ((s >= kUpperArmL && s <= kHandL) || (s >= kUpperArmR && s <= kHandR)) {
        body = upper_left;
        hinge_sum[s] += to_local * elbow[side];
        hinge_weight[s] += elbow_bend[side];
      } else {
        body = upper_left;  // neck, head
      }
      body_sum[s] += to_local * body;
    }
  }
  // The up axis: the signed world axis nearest the mean of feet -> head over the poses.
  Vec3 up_sum = Vec3::Zero();
  for (const GlobalPose& pose : poses)
    up_sum += Unit(pose.position[joint(kHead)] -
                   0.5 * (pose.position[joint(kFootL)] + pose.position[joint(kFootR)]));
  int up_axis = 1;
  for (int a = 0; a < 3; ++a)
    if (std::abs(up_sum[a]) > std::abs(up_sum[up_axis])) up_axis = a;
  Vec3 up = Vec3::Zero();
  up[up_axis] = up_sum[up_axis] < 0 ? -1 : 1;
  profile.to_y_up = up.y() < -0.5 ? Mat3(AxisRotation(0, kPi))
                                  : Mat3(Quat::FromTwoVectors(up, Vec3::UnitY()).toRotationMatrix());
  // The lowest point of the feet: the foot and toe joints and their End Sites (a rig without
  // toe joints, Blender's metarig, has its toe tip there, its ankle well above the floor).
  std::vector<double> lowest;
  for (const GlobalPose& pose : poses) {
    double low = std::numeric_limits<double>::infinity();
    for (int s : {kFootL, kFootR, kToeL, kToeR}) {
      const int j = joint(s);
      if (j < 0) continue;
      low = std::min(low, (profile.to_y_up * pose.position[j]).y());
      if (const auto& end = skeleton.joints[j].end_site)
        low = std::min(low, (profile.to_y_up * (pose.position[j] + pose.rotation[j] * *end)).y());
    }
    lowest.push_back(low);
  }
  std::sort(lowest.begin(), lowest.end());
  const double low = lowest[lowest.size() / 20];
  if (std::abs(low) > 0.25 * profile.leg_length) profile.floor = low;
  for (int s = 0; s < kSlotCount; ++s) {
    const int j = joint(s);
    if (j < 0) continue;
    Vec3 primary, lateral;
    if (s == kPelvis) {
      // Across the hips, and up towards the spine: fixed by the rig's own offsets.
      const Vec3 left = LocalVectorToDescendant(skeleton, profile.neutral_rotation,
                                                profile.neutral_translation, j, joint(kThighL)) -
                        LocalVectorToDescendant(skeleton, profile.neutral_rotation,
                                                profile.neutral_translation, j, joint(kThighR));
      const int above = joint(kSpine1) >= 0 ? kSpine1 : joint(kNeck1) >= 0 ? kNeck1 : kHead;
      const Vec3 hips = 0.5 * (LocalVectorToDescendant(skeleton, profile.neutral_rotation,
                                                       profile.neutral_translation, j,
                                                       joint(kThighL)) +
                               LocalVectorToDescendant(skeleton, profile.neutral_rotation,
                                                       profile.neutral_translation, j,
                                                       joint(kThighR)));
      const Vec3 up = LocalVectorToDescendant(skeleton, profile.neutral_rotation,
                                              profile.neutral_translation, j, joint(above)) -
                      hips;
      primary = Unit(left);
      lateral = up;
    } else {
      primary = primary_of(s);
      // A hinge counts when the limb bends on average by more than about a degree.
      const bool hinge = hinge_weight[s] > 0 && hinge_sum[s].norm() > 0.02 * hinge_weight[s];
      lateral = hinge ? hinge_sum[s] : body_sum[s];
    }
    lateral -= lateral.dot(primary) * primary;
    if (lateral.norm() < 1e-9) lateral = primary.unitOrthogonal();
    lateral.normalize();
    Mat3 frame;
    frame.col(0) = primary;
    frame.col(1) = lateral;
    frame.col(2) = primary.cross(lateral);
    profile.anatomical[j] = frame;
  }
  return profile;
}

}  // namespace

RigProfile ProfileOfPoses(const Skeleton& skeleton, const JointMap& map,
                          const std::vector<GlobalPose>& poses) {
  std::vector<Vec3> offsets;
  for (const Joint& joint : skeleton.joints) offsets.push_back(joint.offset);
  return Profile(skeleton, map, poses, offsets);
}

RigProfile ProfileOfMotion(const Motion& motion, const JointMap& map,
                           const std::vector<char>* use) {
  std::vector<int> frames;
  for (int f = 0; f < motion.frame_count; ++f)
    if (!use || (f < static_cast<int>(use->size()) && (*use)[f])) frames.push_back(f);
  if (frames.empty()) throw Error("retarget: the clip has no frames to profile its rig from");
  const int count = static_cast<int>(frames.size());
  const int samples = std::min(count, 256);
  std::vector<GlobalPose> poses;
  poses.reserve(samples);
  for (int i = 0; i < samples; ++i) {
    const int k = samples == 1 ? 0
                               : static_cast<int>(static_cast<long long>(i) * (count - 1) /
                                                  (samples - 1));
    poses.push_back(GlobalPoseOf(motion, frames[k]));
  }
  // Joints with position channels keep the first used frame's translation where nothing drives
  // them.
  return Profile(motion.skeleton, map, poses, LocalPoseOf(motion, frames.front()).translation);
}

std::vector<char> GivenFrames(int frame_count, const std::vector<std::pair<int, int>>& gaps,
                              const std::vector<int>& keys) {
  std::vector<char> given(frame_count, 1);
  for (const auto& [a, b] : gaps)
    for (int f = std::max(a + 1, 0); f < std::min(b, frame_count); ++f) given[f] = 0;
  for (int k : keys)
    if (k >= 0 && k < frame_count) given[k] = 1;
  return given;
}

Retargeter::Retargeter(RigProfile from, RigProfile to)
    : from_(std::move(from)), to_(std::move(to)) {
  const Skeleton& ts = to_.skeleton;
  const int joints = ts.joint_count();
  if (!(from_.leg_length > 0) || !(to_.leg_length > 0))
    throw Error("retarget: a rig has legs of zero length");
  scale_ = to_.leg_length / from_.leg_length;
  source_.assign(joints, -1);
  direction_from_.assign(joints, -1);
  direction_to_.assign(joints, -1);
  driven_.assign(joints, 0);
  chain_of_.assign(joints, -1);
  chain_index_.assign(joints, -1);
  const JointMap& fm = from_.map;
  const JointMap& tm = to_.map;

  // Chains of different lengths are resampled; chains of the same length map joint to joint.
  auto plan_chain = [&](int first, int count_from, int count_to, int end_from, int end_to) {
    ChainPlan plan;
    for (int i = 0; i < count_from; ++i) plan.from_joints.push_back(fm.joint[first + i]);
    for (int i = 0; i < count_to; ++i) plan.to_joints.push_back(tm.joint[first + i]);
    plan.from_end = fm.joint[end_from];
    plan.to_end = tm.joint[end_to];
    auto fractions = [](const RigProfile& rig, const std::vector<int>& chain) {
      std::vector<double> length;
      double total = 0;
      for (int j : chain) {
        length.push_back(rig.bone[j].norm());
        total += length.back();
      }
      std::vector<double> fraction;
      double sum = 0;
      for (size_t i = 0; i < chain.size(); ++i) {
        fraction.push_back(total > 0 ? sum / total : static_cast<double>(i) / chain.size());
        sum += length[i];
      }
      return fraction;
    };
    plan.from_fraction = fractions(from_, plan.from_joints);
    plan.to_fraction = fractions(to_, plan.to_joints);
    const int index = static_cast<int>(chains_.size());
    for (int i = 0; i < count_to; ++i) {
      chain_of_[plan.to_joints[i]] = index;
      chain_index_[plan.to_joints[i]] = i;
      driven_[plan.to_joints[i]] = 1;
    }
    chains_.push_back(plan);
  };
  const int spine_from = fm.spine_count(), spine_to = tm.spine_count();
  const int neck_from = fm.neck_count(), neck_to = tm.neck_count();
  const int spine_end_from = neck_from > 0 ? kNeck1 : kHead;
  const int spine_end_to = neck_to > 0 ? kNeck1 : kHead;
  const bool resample_spine = spine_from > 0 && spine_to > 0 && spine_from != spine_to;
  const bool resample_neck = neck_from > 0 && neck_to > 0 && neck_from != neck_to;
  if (resample_spine) plan_chain(kSpine1, spine_from, spine_to, spine_end_from, spine_end_to);
  if (resample_neck) plan_chain(kNeck1, neck_from, neck_to, kHead, kHead);
  for (int s = 0; s < kSlotCount; ++s) {
    const int j = tm.joint[s];
    if (j < 0 || fm.joint[s] < 0) continue;
    if ((IsSpine(s) && resample_spine) || (IsNeck(s) && resample_neck)) continue;
    source_[j] = fm.joint[s];
    driven_[j] = 1;
    const int next_from = NextSlot(fm, s), next_to = NextSlot(tm, s);
    if (next_from >= 0 && next_to >= 0 && to_.bone[j].norm() > 0) {
      direction_from_[j] = fm.joint[s];
      direction_to_[j] = fm.joint[next_from];
    }
  }
  for (int m = tm.joint[kPelvis]; m >= 0; m = ts.joints[m].parent) {
    if (HasPositionChannel(ts.joints[m])) {
      mover_ = m;
      break;
    }
  }
  if (mover_ < 0)
    throw Error("retarget: the target skeleton's pelvis '" + ts.joints[tm.joint[kPelvis]].name +
                "' and the joints above it have no position channel: it cannot move");
  moves_.assign(joints, 0);
  for (int j = 0; j < joints; ++j) {
    for (int a = j; a >= 0; a = ts.joints[a].parent)
      if (a == mover_) moves_[j] = 1;
  }
}

GlobalPose Retargeter::Retarget(const GlobalPose& given, const std::vector<Mat3>* undriven) const {
  const Skeleton& ts = to_.skeleton;
  // The source pose in a Y-up world; the result is turned into the target's own world below.
  GlobalPose pose = given;
  for (size_t j = 0; j < pose.rotation.size(); ++j) {
    pose.rotation[j] = from_.to_y_up * given.rotation[j];
    pose.position[j] = from_.to_y_up * given.position[j];
  }
  const int joints = ts.joint_count();
  GlobalPose out;
  out.rotation.resize(joints);
  out.position.resize(joints);
  // The source's anatomical frames in the world.
  auto world_frame = [&](int from_joint) -> Mat3 {
    return pose.rotation[from_joint] * from_.anatomical[from_joint];
  };
  for (int j = 0; j < joints; ++j) {
    const int p = ts.joints[j].parent;
    const Mat3 parent = p < 0 ? Mat3::Identity() : out.rotation[p];
    Mat3 g;
    Vec3 direction = Vec3::Zero();
    if (!HasRotationChannel(ts.joints[j])) {
      g = parent;
    } else if (chain_of_[j] >= 0) {
      const ChainPlan& plan = chains_[chain_of_[j]];
      const int i = chain_index_[j];
      // Orientation and position along the source chain at a fraction of its length.
      auto along = [&](double c, Mat3* orientation, Vec3* position) {
        const int n = static_cast<int>(plan.from_joints.size());
        int k = n - 1;
        while (k > 0 && plan.from_fraction[k] > c) --k;
        const double start = plan.from_fraction[k];
        const double stop = k + 1 < n ? plan.from_fraction[k + 1] : 1.0;
        const double w = stop > start ? std::clamp((c - start) / (stop - start), 0.0, 1.0) : 0.0;
        const int a = plan.from_joints[k];
        const int b = k + 1 < n ? plan.from_joints[k + 1] : plan.from_end;
        if (orientation) {
          if (k + 1 < n) {
            *orientation = QuatToMatrix(
                Slerp(MatrixToQuat(world_frame(a)), MatrixToQuat(world_frame(b)), w));
          } else {
            *orientation = world_frame(a);
          }
        }
        if (position) {
          // A cubic Hermite curve through the chain's points (tangents by finite differences
          // over the fractions), so that a chain resampled there and back keeps its bend
          // better than the straight segments between its joints would.
          auto point = [&](int q) {
            return pose.position[q < n ? plan.from_joints[q] : plan.from_end];
          };
          auto fraction = [&](int q) { return q < n ? plan.from_fraction[q] : 1.0; };
          auto tangent = [&](int q) -> Vec3 {
            const int lo = std::max(q - 1, 0), hi = std::min(q + 1, n);
            const double du = fraction(hi) - fraction(lo);
            return du > 0 ? Vec3((point(hi) - point(lo)) / du) : Vec3::Zero();
          };
          const double h = stop - start;
          const double w2 = w * w, w3 = w2 * w;
          *position = (2 * w3 - 3 * w2 + 1) * point(k) + (w3 - 2 * w2 + w) * h * tangent(k) +
                      (-2 * w3 + 3 * w2) * point(k + 1) + (w3 - w2) * h * tangent(k + 1);
        }
      };
      Mat3 orientation;
      Vec3 here, next;
      const double c = plan.to_fraction[i];
      const double c_next =
          i + 1 < static_cast<int>(plan.to_joints.size()) ? plan.to_fraction[i + 1] : 1.0;
      along(c, &orientation, &here);
      along(c_next, nullptr, &next);
      g = orientation * to_.anatomical[j].transpose();
      direction = next - here;
    } else if (source_[j] >= 0) {
      g = world_frame(source_[j]) * to_.anatomical[j].transpose();
      if (direction_from_[j] >= 0)
        direction = pose.position[direction_to_[j]] - pose.position[direction_from_[j]];
    } else {
      g = parent * (undriven ? (*undriven)[j] : to_.neutral_rotation[j]);
    }
    if (direction.norm() > 0) g = SwungTowards(g, to_.bone[j], direction);
    out.rotation[j] = g;
    out.position[j] = p < 0 ? to_.neutral_translation[j]
                            : Vec3(out.position[p] + parent * to_.neutral_translation[j]);
  }
  // The hip centre follows the source's, scaled.
  const JointMap& fm = from_.map;
  const JointMap& tm = to_.map;
  const Vec3 from_hips = 0.5 * (pose.position[fm.joint[kThighL]] + pose.position[fm.joint[kThighR]]);
  const Vec3 to_hips = 0.5 * (out.position[tm.joint[kThighL]] + out.position[tm.joint[kThighR]]);
  const Vec3 floor_from(0, from_.floor, 0), floor_to(0, to_.floor, 0);
  const Vec3 shift = scale_ * (from_hips - floor_from) + floor_to - to_hips;
  for (int j = 0; j < joints; ++j)
    if (moves_[j]) out.position[j] += shift;
  if (!to_.to_y_up.isIdentity()) {
    const Mat3 from_y_up = to_.to_y_up.transpose();
    for (int j = 0; j < joints; ++j) {
      out.rotation[j] = from_y_up * out.rotation[j];
      out.position[j] = from_y_up * out.position[j];
    }
  }
  return out;
}

Motion RetargetMotion(const Motion& motion, const Retargeter& retargeter) {
  Motion out;
  out.skeleton = retargeter.to().skeleton;
  out.frame_time = motion.frame_time;
  out.frame_count = motion.frame_count;
  const int channels = out.skeleton.channel_count();
  out.values.assign(static_cast<size_t>(out.frame_count) * channels, 0.0);
  for (int f = 0; f < motion.frame_count; ++f) {
    const GlobalPose pose = retargeter.Retarget(GlobalPoseOf(motion, f));
    ChannelsOfGlobalPose(out.skeleton, pose, f > 0 ? out.frame(f - 1) : nullptr, out.frame(f));
  }
  return out;
}

Motion SampleMotion(const Motion& motion, const std::vector<double>& positions, double frame_time) {
  const Skeleton& skeleton = motion.skeleton;
  const int channels = skeleton.channel_count();
  Motion out;
  out.skeleton = skeleton;
  out.frame_time = frame_time;
  out.frame_count = static_cast<int>(positions.size());
  out.values.assign(positions.size() * channels, 0.0);
  const std::vector<int> offsets = skeleton.channel_offsets();
  for (size_t i = 0; i < positions.size(); ++i) {
    const double x = positions[i];
    if (!(x >= 0) || x > motion.frame_count - 1 + 1e-9)
      throw Error("retarget: sample position " + std::to_string(x) + " is outside the clip's 0.." +
                  std::to_string(motion.frame_count - 1));
    const int f = std::min(static_cast<int>(std::floor(x)), motion.frame_count - 1);
    const double w = x - f;
    double* line = out.frame(static_cast<int>(i));
    if (w < 1e-9 || f + 1 >= motion.frame_count) {
      std::copy(motion.frame(f), motion.frame(f) + channels, line);
      continue;
    }
    const LocalPose a = LocalPoseOf(motion, f);
    const LocalPose b = LocalPoseOf(motion, f + 1);
    LocalPose mixed = a;
    for (int j = 0; j < skeleton.joint_count(); ++j) {
      mixed.rotation[j] =
          QuatToMatrix(Slerp(MatrixToQuat(a.rotation[j]), MatrixToQuat(b.rotation[j]), w));
      mixed.translation[j] = (1 - w) * a.translation[j] + w * b.translation[j];
    }
    // Euler angles continue the frame before this sample (the source frame f).
    const double* previous = i > 0 ? out.frame(static_cast<int>(i) - 1) : motion.frame(f);
    ChannelsOfGlobalPose(skeleton, ForwardKinematics(skeleton, mixed), previous, line);
  }
  return out;
}

double FramesPerFrame(double from_fps, double to_fps) {
  const double ratio = from_fps / to_fps;
  return std::abs(ratio - 1) <= kSameRateTolerance ? 1.0 : ratio;
}

Motion ResampleMotion(const Motion& motion, double fps) {
  if (!(fps >= kMinFramesPerSecond))
    throw Error("retarget: " + std::to_string(fps) + " fps is below the " +
                std::to_string(static_cast<int>(kMinFramesPerSecond)) + " fps silk works with");
  const double step = FramesPerFrame(motion.fps(), fps);  // source frames per output frame
  if (step == 1) {
    Motion same = motion;
    same.frame_time = 1.0 / fps;
    return same;
  }
  const int count = static_cast<int>(std::floor((motion.frame_count - 1) / step + 1e-6)) + 1;
  std::vector<double> positions;
  for (int k = 0; k < count; ++k)
    positions.push_back(std::min(k * step, static_cast<double>(motion.frame_count - 1)));
  return SampleMotion(motion, positions, 1.0 / fps);
}

}  // namespace silk
