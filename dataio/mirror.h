#pragma once

// Left/right mirroring of root-space poses (`silk train --mirror`, fill's mirror average): the
// motion reflected across a vertical plane, each left joint taking its right partner's place.
// The mirrored motion is a motion of the same skeleton, so only skeletons whose left and right
// sides are mirror images in the rest pose (LaFAN1's) can be mirrored. See docs/training.md,
// "Mirroring".

#include <optional>
#include <string>
#include <vector>

#include "dataio/features.h"
#include "dataio/rotation.h"
#include "dataio/skeleton.h"

namespace silk {

// The name of a joint's mirror partner by the usual conventions: "Left"/"Right" anywhere
// (any case: LeftUpLeg, leftfoot, LEFTHAND), suffixes "_L"/"_R", ".L"/".R", "_l"/"_r" (Foot_L),
// prefixes "L_"/"R_", "l_"/"r_", and a single "L"/"R" or "l"/"r" before the rest of the name
// (LHipJoint, lfemur). Every candidate, in that order; the caller keeps the first that names a
// joint.
std::vector<std::string> MirrorNameCandidates(const std::string& name);

struct MirrorMap {
  std::vector<int> partner;  // per joint: its mirror image (itself for a joint on the plane)
  // The reflection that maps the rest pose's left side onto its right side, I - 2 a a^T with a
  // the rest pose's left-right axis (a coordinate axis for LaFAN1: Z).
  Mat3 rest_reflection = Mat3::Identity();
};

// Pairs the joints by name (MirrorNameCandidates; a pairing must be mutual, and partners'
// parents must be partners) and checks that every joint's rest offset is the mirror image of
// its partner's (to 1 % of its length, at least 0.01 file units), and that the rig's pelvis is
// its own partner. Throws silk::Error, one line naming the joint, for a skeleton that is not
// left/right symmetric.
MirrorMap MirrorMapOf(const Skeleton& skeleton, const FeatureRig& rig);

// The mirror image of one pose (PoseSize(J) values, the feature layout of dataio/features.h):
// world positions reflected across the world's XY plane (z -> -z), joint frames G -> M G S
// (M the world reflection, S = rest_reflection), each joint moved to its partner's place, then
// the features computed again (PoseOfGlobal, so the facing is the mirrored pelvis's).
void MirrorPose(const MirrorMap& map, const FeatureRig& rig, const double* pose, double* out);

// auto | on | off of the options that mirror (silk train --mirror, silk fill and silk eval
// --mirror-average). ParseMirrorMode throws silk::Error naming `option` for another word.
enum class MirrorMode { kAuto, kOn, kOff };
MirrorMode ParseMirrorMode(const std::string& text, const std::string& option = "--mirror");
// The pairing a mode asks for: off none; on MirrorMapOf (its error, prefixed with `option`,
// for an asymmetric rig); auto MirrorMapOf where the rig is symmetric, else none, with
// MirrorMapOf's reason in `why_not` when given.
std::optional<MirrorMap> MirrorMapFor(MirrorMode mode, const Skeleton& skeleton,
                                      const FeatureRig& rig, const std::string& option,
                                      std::string* why_not = nullptr);

}  // namespace silk
