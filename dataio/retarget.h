#pragma once

// Retargeting: the motion of one humanoid rig carried onto another, slot by slot through each
// rig's joint map, in double precision (docs/retargeting.md).
//
// Every mapped joint has an anatomical frame in its own local frame (RigProfile::anatomical):
// its first axis runs along the bone towards the next slot, its second is the slot's lateral
// axis (the knee's or the elbow's hinge for a limb, the body's left for the pelvis, spine, neck,
// head and clavicles), found from the rig's own poses, so that the BVH rest pose and the rig's
// bone-axis conventions do not matter. A joint of the target rig then takes the world
// orientation of the source joint's anatomical frame, G_to = G_from F_from F_to^T, and is turned
// by the smallest rotation that makes its bone point where the source bone points. Spine and
// neck chains of different lengths are resampled along the chain. The hip centre's position is
// scaled by the ratio of leg lengths (root height and step length), about the world origin
// on the floor.
// A rig whose up axis is not +Y (Z up, say) is turned to Y up on the way and back.

#include <utility>
#include <vector>

#include "dataio/fk.h"
#include "dataio/joint_map.h"
#include "dataio/skeleton.h"

namespace silk {

struct RigProfile {
  Skeleton skeleton;
  JointMap map;
  // Per joint: the joint's anatomical frame in its local frame (columns: along the bone, the
  // lateral axis, their cross product); identity for unmapped joints.
  std::vector<Mat3> anatomical;
  // Per joint: the local transform a joint keeps when retargeting does not drive it (unmapped,
  // or its slot empty in the other rig): the mean over the profiled poses (translations: the
  // local translation of the first one).
  std::vector<Mat3> neutral_rotation;
  std::vector<Vec3> neutral_translation;
  // Per joint: the vector from the joint to its slot's next slot (thigh -> shin, spine1 ->
  // spine2 or the neck, ...) in the joint's local frame; zero where there is none.
  std::vector<Vec3> bone;
  double leg_length = 0;  // thigh + shin, mean of both sides (file units)
  // The turn of the rig's world that brings its up axis (the signed world axis nearest the
  // mean direction from the feet to the head) onto +Y: identity for a Y-up rig.
  Mat3 to_y_up = Mat3::Identity();
  // The floor's height in that Y-up world: 0, unless the feet of the profiled poses stay far
  // from y = 0 (the 5th-percentile height of their lowest point, a foot or toe joint or its End
  // Site, more than a quarter of a leg away), when it is that height (a rig whose origin is its
  // hips, say).
  double floor = 0;
};

// The profile of a rig from its own motion: up to 256 frames spread over the clip, or over the
// frames `use` marks (e.g. a fill's given frames, GivenFrames, so that what lies inside a gap
// does not change its fill).
RigProfile ProfileOfMotion(const Motion& motion, const JointMap& map,
                           const std::vector<char>* use = nullptr);
// Per frame of a clip of `frame_count` frames: 0 inside the gaps (a, b) (frames a+1 .. b-1)
// except at the keys, else 1.
std::vector<char> GivenFrames(int frame_count, const std::vector<std::pair<int, int>>& gaps,
                              const std::vector<int>& keys);
// The profile from any set of world poses of `skeleton` (e.g. a model's mean pose). Throws a
// one-line silk::Error if `poses` is empty.
RigProfile ProfileOfPoses(const Skeleton& skeleton, const JointMap& map,
                          const std::vector<GlobalPose>& poses);

class Retargeter {
 public:
  // Throws a one-line silk::Error if `to` cannot move (no position channel on its pelvis or
  // above it).
  Retargeter(RigProfile from, RigProfile to);
  const RigProfile& from() const { return from_; }
  const RigProfile& to() const { return to_; }
  double scale() const { return scale_; }  // to's leg length / from's

  // A world pose of to's skeleton, consistent with its channels (ChannelsOfGlobalPose), from a
  // world pose of from's. `undriven`: local rotations for to's joints that no slot drives
  // (indexed by to's joints; nullptr: their neutral rotation).
  GlobalPose Retarget(const GlobalPose& pose, const std::vector<Mat3>* undriven = nullptr) const;
  // Whether to's joint j takes its rotation from the source (a slot both rigs fill, or a chain
  // slot both rigs have a chain for).
  bool driven(int joint) const { return driven_[joint]; }

 private:
  struct ChainPlan {  // one chain (spine or neck) of `to` resampled from `from`'s
    std::vector<int> from_joints, to_joints;  // chain joints, bottom up
    int from_end = -1, to_end = -1;           // the joint above the chain (neck1 or head)
    std::vector<double> from_fraction, to_fraction;  // of each joint along the chain
  };
  RigProfile from_, to_;
  double scale_ = 1;
  std::vector<int> source_;          // per to joint: from's joint of the same slot, -1 if none
  std::vector<int> direction_from_;  // per to joint: from's joints whose difference the bone
  std::vector<int> direction_to_;    //   should follow (source_[j] -> next slot), -1 if none
  std::vector<char> driven_;
  std::vector<ChainPlan> chains_;
  std::vector<int> chain_of_, chain_index_;  // per to joint: its chain and place there, -1
  int mover_ = -1;  // to's pelvis or the nearest joint above it with position channels
  std::vector<char> moves_;  // per to joint: whether it lies in mover_'s subtree
};

// `motion` retargeted frame by frame (same frames and frame time) onto `retargeter.to()`.
Motion RetargetMotion(const Motion& motion, const Retargeter& retargeter);

// The motion sampled at fractional frame positions (0 = the first frame): local rotations by
// slerp and position channels linearly between the two frames around each position; a
// position that is a whole number copies that frame's channel values exactly. Positions must
// lie in [0, frame_count - 1]. Euler angles stay continuous from sample to sample.
Motion SampleMotion(const Motion& motion, const std::vector<double>& positions, double frame_time);
// The motion at another frame rate: frames at times k / fps from the first frame's up to the
// last (SampleMotion). Rates within kSameRateTolerance of each other are the same rate: the
// frames are kept as they are, with the new frame time (BVH files print the frame time with 6
// decimals: LaFAN1's 0.033333 s is 29.9997 fps). Throws a one-line silk::Error for fps below
// kMinFramesPerSecond.
Motion ResampleMotion(const Motion& motion, double fps);
inline constexpr double kMinFramesPerSecond = 10.0;
inline constexpr double kSameRateTolerance = 1e-3;  // relative
// Frames at `from_fps` per frame at `to_fps`: exactly 1 for rates the same to within
// kSameRateTolerance, the one rule for "the same frame rate".
double FramesPerFrame(double from_fps, double to_fps);

}  // namespace silk
