#pragma once

// Foot contacts (docs/fill.md "Foot lock"): which foot joints are planted on the
// ground in a run of poses, by a height and a speed threshold. Used by `silk fill --foot-lock`
// (LockFeet, lib/fill/fill_clip.h) and by the foot-skate metric of `silk eval` (lib/eval).

#include <string>
#include <vector>

#include "dataio/features.h"
#include "dataio/skeleton.h"

namespace silk {

// A foot joint is in contact at a frame when its height above the ground plane y = 0 is under
// `height` and its horizontal speed under `speed` (file units, per frame). Defaults for
// centimetres at 30 fps (LaFAN1, Bandai Namco), measured on LaFAN1 (docs/fill.md).
struct ContactThresholds {
  double height = 15.0;  // cm above y = 0
  double speed = 1.0;    // cm per frame (30 cm/s at 30 fps)
  // LockFeet only: in generated frames a foot counts as planted below this speed (a model's
  // planted feet slide more than captured ones: that is what the lock removes), or while it
  // stays within `pin_radius` (horizontally) of a given frame's planted foot next to it.
  double generated_speed = 2.0;
  double pin_radius = 10.0;
};

// The feet: the end joints of the leg chains (FindIkChains legs: LeftFoot/RightFoot, Foot_L/
// Foot_R, ...), in skeleton order; empty when none is found.
std::vector<int> FindFootJoints(const Skeleton& skeleton);
// "--feet A,B": joint names; throws silk::Error naming an unknown joint.
std::vector<int> ParseFootJoints(const Skeleton& skeleton, const std::string& names);

// World position of `joint` in a pose (PosesOf layout: trajectory + root-space positions).
Vec3 WorldJointPosition(const double* pose, int joints, int joint);

// Contacts of one joint over `positions` (world, consecutive frames): the speed of frame t is
// the horizontal distance to frame t-1 (frame 0: to frame 1; a single frame: 0).
std::vector<char> DetectContacts(const std::vector<Vec3>& positions,
                                 const ContactThresholds& thresholds);

}  // namespace silk
