#pragma once

// Filling gaps in a clip (`silk fill`, design sections 1, 2, 4; docs/fill.md): gap parsing and
// validation, the pose windows a model receives, the SLERP/LERP interpolation baseline, and the
// splicing of generated frames into a BVH motion or a feature clip. Frames outside the gaps are
// never touched.

#include <functional>
#include <string>
#include <vector>

#include "dataio/features.h"
#include "dataio/ik.h"
#include "dataio/skeleton.h"
#include "lib/windows/layout.h"

namespace silk {

// A gap: frames a+1 .. b-1 are generated from frames a-9 .. a and the keyframe b.
struct Gap {
  int a = 0;
  int b = 0;
  int missing() const { return b - a - 1; }
  bool operator==(const Gap& other) const { return a == other.a && b == other.b; }
};

// "A:B" (two non-negative decimal integers) -> Gap; throws silk::Error naming the text for
// anything else. Does not check the gap against a clip (ValidateGaps does).
Gap ParseGap(const std::string& text);
std::string GapName(const Gap& gap);  // "A:B"

// Checks every gap against a clip of `frame_count` frames and against each other, and returns
// them sorted by start. One-line silk::Error for: no gap; fewer than 10 context frames
// (a < 9); no keyframe after the gap (b >= frame_count); an empty gap (b <= a + 1); two gaps
// that overlap; a gap whose context frames a-9..a fall inside another gap's generated frames
// (every gap is filled from the original frames, all at once, so that a model can batch them).
std::vector<Gap> ValidateGaps(std::vector<Gap> gaps, int frame_count);

// What a model receives for one gap, everything in the clip's world frame.
//   poses:       frames a-9 .. b, one row per frame (PoseSize(J) columns): rows 0..9 are the
//                context frames a-9..a, rows 10 .. 10+missing-1 the missing frames (zeros),
//                the last row the keyframe b. rows() = b - a + 10.
//   velocities:  one row per row of `poses` (VelocityOf layout) by the design's rule: a context
//                frame t uses the pair (t-1, t); when t-1 is not available (t = 0, or t-1 is a
//                generated frame of another gap) it uses (t, t+1); the keyframe b uses
//                (b, b+1), zero when the clip ends at b; missing rows are zero.
//   before_context: the pose of frame a-10 when the first context row's velocity used it,
//                else empty (size 0).
//   after_target: the pose of frame b+1 when it exists, else empty (size 0).
struct GapWindow {
  Gap gap;
  int joints = 0;
  double fps = 30.0;
  PoseMatrix poses;
  PoseMatrix velocities;
  Eigen::RowVectorXd before_context;
  Eigen::RowVectorXd after_target;

  int anchor_row() const { return kContextFrames - 1; }  // the start keyframe a
  int target_row() const { return static_cast<int>(poses.rows()) - 1; }
};

// The model seam. A filler receives ALL gaps of a clip at once (so that it can batch them) and
// must set generated->at(i) to the gap's missing() rows of poses (PoseSize(J) columns each),
// frames a+1 .. b-1 of windows[i], in the clip's world frame. `generated` arrives sized to
// windows.size(). It throws silk::Error on failure.
using PoseFiller =
    std::function<void(const std::vector<GapWindow>& windows, std::vector<PoseMatrix>* generated)>;

// The windows of validated gaps of a clip whose poses are `poses` (frame_count rows).
std::vector<GapWindow> GapWindowsOf(const PoseMatrix& poses, double fps,
                                    const std::vector<Gap>& gaps);
// The same for a BVH motion: poses (PosesOf layout, `rig`) of only the frames the windows use.
std::vector<GapWindow> GapWindowsOf(const Motion& motion, const FeatureRig& rig,
                                    const std::vector<Gap>& gaps);

// A window's poses made translation- and yaw-invariant as the model expects (design section 1):
// the trajectory moved so that the start keyframe a sits at the origin facing +X; missing rows
// stay zero. WorldOfCanonical maps poses in that frame (e.g. a model's output rows) back to the
// clip's world frame in place.
PoseMatrix CanonicalWindowPoses(const GapWindow& window);
void WorldOfCanonical(const GapWindow& window, PoseMatrix* poses);

// Pose-space interpolation between two poses (docs/fill.md): `missing` rows with weights
// w = k / (missing + 1), k = 1..missing: trajectory (x, z) and root-space joint positions
// LERPed, trajectory yaw along the shorter arc, root-space joint orientations SLERPed (6D ->
// Gram-Schmidt -> quaternion -> Slerp -> 6D).
PoseMatrix InterpolatePoses(const double* pose_a, const double* pose_b, int joints, int missing);
// The interpolation baseline as a PoseFiller: InterpolatePoses of each window's rows a and b.
PoseFiller InterpolationFiller();

// BVH interpolation baseline, in place: for each gap, frame a + k (k = 1..missing) gets per
// joint the Slerp of the local rotations of frames a and b with weight k / (b - a) and the
// LERP of every position channel; Euler angles in each joint's channel order, continuous from
// frame a on. Other frames are not touched.
void InterpolateMotionGaps(Motion* motion, const std::vector<Gap>& gaps);

// Fills the gaps of a feature clip's poses in place with `filler` (one call for all gaps).
void FillPoses(PoseMatrix* poses, double fps, const std::vector<Gap>& gaps,
               const PoseFiller& filler);

// Fills the gaps of a BVH motion in place with `filler` (one call for all gaps): the generated
// poses go back to channels through analytic IK on `ik_chains` (MotionOfPoses), Euler angles
// continuous from frame a, and replace frames a+1..b-1 only.
void FillMotion(Motion* motion, const FeatureRig& rig, const std::vector<Gap>& gaps,
                const PoseFiller& filler, const std::vector<IkChain>& ik_chains);

}  // namespace silk
