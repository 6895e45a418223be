#pragma once

// Analytic two-bone IK (hip-knee-ankle, shoulder-elbow-wrist) on a global pose, used when
// features go back to BVH (see docs/features.md).

#include <string>
#include <vector>

#include "dataio/fk.h"
#include "dataio/skeleton.h"

namespace silk {

enum class IkMode { kNone, kLegs, kLimbs };

// "none", "legs" or "limbs"; throws silk::Error otherwise.
IkMode ParseIkMode(const std::string& text);

// A two-bone chain: `mid` is a child of `root`, `end` a child of `mid`.
struct IkChain {
  int root = -1;
  int mid = -1;
  int end = -1;
};

// Legs (and, for kLimbs, arms) found by the naming conventions of LaFAN1
// (LeftUpLeg/LeftLeg/LeftFoot, LeftArm/LeftForeArm/LeftHand), Bandai Namco
// (UpperLeg_L/LowerLeg_L/Foot_L, UpperArm_L/LowerArm_L/Hand_L), Mixamo (the same with a
// "mixamorig:" prefix) and CMU (lfemur/ltibia/lfoot, lhumerus/lradius/lwrist); names compare
// case-insensitively with any "prefix:" ignored. A limb that is not found is skipped.
std::vector<IkChain> FindIkChains(const Skeleton& skeleton, IkMode mode);

// Explicit chains "A,B,C;D,E,F" by joint name; throws silk::Error for an unknown name or a
// chain whose joints are not parent -> child -> grandchild.
std::vector<IkChain> ParseIkChains(const Skeleton& skeleton, const std::string& text);

// Relative precision of a float32 value (half a unit in the last place): feature streams and
// model outputs store poses as float32.
constexpr double kFloat32Precision = 0x1p-24;

// Bends one chain of `pose` (a pose consistent with the skeleton: positions follow from the
// rotations by FK) so that the end joint reaches `target` (when the distance from the root
// joint is within the bone lengths; otherwise the chain points at it, fully stretched or
// folded), with the mid joint in the plane of root, target and `pole`. The root joint keeps its
// position, the end joint its global rotation; bone lengths are those of `pose`. Every other
// joint below `root` keeps its transform relative to its parent.
//
// `tolerance` (>= 0, length units) is how far the end joint may be from `target` by rounding
// alone (IkTolerance). An end joint already within it leaves the pose unchanged. Otherwise the
// distance root -> end keeps its current value while that is within `tolerance` of the
// distance root -> target, then blends linearly to the exact distance at 2 x `tolerance`: the
// knee angle, ill-conditioned near full extension (it moves with the square root of the
// change in distance), is never bent by noise. The end joint ends within `tolerance` of a
// reachable target (exactly on it once the distances differ by 2 x `tolerance` or more).
// With 0, every reachable target is met exactly.
void SolveTwoBoneIk(const Skeleton& skeleton, const IkChain& chain, const Vec3& target,
                    const Vec3& pole, GlobalPose& pose, double tolerance = 0.0);

// The tolerance for `chain` when the predicted positions and rotations (root-space, see
// features.h) were rounded to a relative `precision` (kFloat32Precision for a stream): a bound
// on how far the consistent pose's end joint can lie from the predicted one because of that
// rounding alone, kIkToleranceUlps x precision x (|root-space position of the anchor| +
// |root-space position of the end joint| + the bone lengths of `pose` from the anchor to the
// end joint). The anchor is the skeleton's root, or the deepest joint on the way to the end
// joint that, like all joints above it, has the three position channels (its consistent
// position is its predicted one). `root_space_positions` points at the pose's 3J root-space
// positions.
double IkTolerance(const Skeleton& skeleton, const IkChain& chain, const GlobalPose& pose,
                   const double* root_space_positions, double precision);
constexpr double kIkToleranceUlps = 8.0;

}  // namespace silk
