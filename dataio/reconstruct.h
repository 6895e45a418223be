#pragma once

// Root-space poses back to a BVH Motion with the source skeleton (design section 2): world
// rotations from the 6D (Gram-Schmidt) and the trajectory, analytic two-bone IK, local
// rotations L_j = G_parent^-1 G_j, Euler angles in each joint's own channel order, continuous
// from frame to frame. See docs/features.md.

#include <vector>

#include "dataio/features.h"
#include "dataio/fk.h"
#include "dataio/ik.h"
#include "dataio/skeleton.h"

namespace silk {

struct ReconstructOptions {
  std::vector<IkChain> ik_chains;  // empty: no IK
  // Channel values (one motion line) the first frame's Euler angles are chosen closest to;
  // empty: the principal solution.
  std::vector<double> seed_channels;
  // Relative precision the poses' values were rounded to (float32 for a feature stream or a
  // model's output); sets each chain's IK tolerance (IkTolerance). 0: IK meets every
  // reachable target exactly.
  double value_precision = kFloat32Precision;
};

// The global pose the BVH can express, from a predicted one: every joint takes its predicted
// world rotation (its parent's if it has no rotation channels); a joint with position
// channels takes the translation G_parent^-1 (p_j - p_parent) of the predicted pose (the
// components it has no channel for stay OFFSET), a joint without keeps its OFFSET; positions
// then follow by FK.
GlobalPose ConsistentGlobalPose(const Skeleton& skeleton, const GlobalPose& predicted);

// One motion line for a consistent global pose: local rotations G_parent^-1 G_j as Euler angles
// in each joint's channel order (closest to `previous`, a motion line, if not null), position
// channels from G_parent^-1 (p_j - p_parent) (a root: its world position).
void ChannelsOfGlobalPose(const Skeleton& skeleton, const GlobalPose& pose, const double* previous,
                          double* channels_out);

// Poses (frame_count x PoseSize(J)) back to a Motion with `skeleton`: per frame
// GlobalPoseOfFeatures, ConsistentGlobalPose, IK of each chain towards the predicted end
// position with the predicted mid joint as pole (within the chain's IkTolerance for
// `options.value_precision`), ChannelsOfGlobalPose continuing the previous frame.
Motion MotionOfPoses(const PoseMatrix& poses, const Skeleton& skeleton, double frame_time,
                     const ReconstructOptions& options = {});

}  // namespace silk
