#pragma once

// Gaps in a clip (design sections 1, 2, 4; docs/fill.md): gap parsing and validation, the pose
// windows a model receives, the SLERP/LERP interpolation baseline and what a fill keeps of the
// given frames. Filling a clip with them is lib/fill/fill_clip.h's.

#include <functional>
#include <string>
#include <vector>

#include "dataio/features.h"
#include "dataio/ik.h"
#include "dataio/skeleton.h"
#include "lib/windows/contacts.h"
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
// `context_frames`: the context a gap needs in the clip's own frames (a clip filled at another
// frame rate than its own, through the joint map, checks the model's context itself).
std::vector<Gap> ValidateGaps(std::vector<Gap> gaps, int frame_count,
                              int context_frames = kContextFrames);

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
  // Animator control (docs/fill.md "Keys inside a gap, a given root path"): frames
  // a < K < b whose rows (K - a + 9) of `poses` hold the input's pose (their velocity rows
  // stay zero: the neighbours are generated), sorted; and whether the trajectory columns
  // (0..3) of every other missing row hold a given root path (the rest of those rows zero).
  std::vector<int> keys;
  bool root_given = false;
  // With root_given, per row of `poses`: whether the given facing is pinned in the output (1)
  // or only given to the filler (0), as FillControl::root_facing_defined says.
  std::vector<char> facing_pinned;

  int anchor_row() const { return kContextFrames - 1; }  // the start keyframe a
  int target_row() const { return static_cast<int>(poses.rows()) - 1; }
  int row_of_frame(int frame) const { return frame - gap.a + anchor_row(); }
  bool is_key_row(int row) const;
};

// What `silk fill` keeps of the input inside the gaps besides the context and keyframes.
struct FillControl {
  std::vector<int> keys;  // frames kept exactly; each strictly inside one gap (ValidateKeys)
  bool root = false;      // --root: the trajectory (x, z, facing) inside the gaps is given
  // With `root`: the trajectory (4 columns, PosesOf layout, the clip's world frame) of every
  // frame of the clip (rows = the clip's frames) when it comes from elsewhere (--root FILE,
  // AlignedRootPath, lib/fill/fill_clip.h); empty = the clip's own trajectory (--root keep).
  PoseMatrix root_path;
  // With `root`: per frame of the clip, whether the path's facing is well defined there
  // (FacingDefinedFrames of the poses the path comes from); empty = everywhere. Where it is not,
  // ApplyKnownRows pins the path's ground position only.
  std::vector<char> root_facing_defined;
  // --foot-lock auto: the foot joints to pin while planted (empty = off); see LockFeet
  // (lib/fill/fill_clip.h). With `parents` (JointParents of the skeleton) the joints below a
  // foot move with it.
  std::vector<int> feet;
  std::vector<int> parents;
  ContactThresholds contacts;
};

// Keys against validated gaps: sorted; throws a one-line silk::Error for a key that is not
// strictly inside a gap (on a gap's keyframe a or b, or outside every gap) or given twice.
std::vector<int> ValidateKeys(std::vector<int> keys, const std::vector<Gap>& gaps);
// "K[,K2...]" -> frames; throws silk::Error for anything but non-negative decimal integers.
std::vector<int> ParseKeyList(const std::string& text);

// The model seam. A filler receives ALL gaps of a clip at once (so that it can batch them) and
// must set generated->at(i) to the gap's missing() rows of poses (PoseSize(J) columns each),
// frames a+1 .. b-1 of windows[i], in the clip's world frame. `generated` arrives sized to
// windows.size(). It throws silk::Error on failure.
using PoseFiller =
    std::function<void(const std::vector<GapWindow>& windows, std::vector<PoseMatrix>* generated)>;

// The windows of validated gaps of a clip whose poses are `poses` (frame_count rows).
// With `control`, the keys inside each gap and the root path fill their rows (GapWindow::keys,
// root_given).
std::vector<GapWindow> GapWindowsOf(const PoseMatrix& poses, double fps,
                                    const std::vector<Gap>& gaps, const FillControl& control = {});
// The same for a BVH motion: poses (PosesOf layout, `rig`) of only the frames the windows use.
std::vector<GapWindow> GapWindowsOf(const Motion& motion, const FeatureRig& rig,
                                    const std::vector<Gap>& gaps, const FillControl& control = {});

// A window's poses made translation- and yaw-invariant as the model expects (design section 1):
// the trajectory moved so that the start keyframe a sits at the origin facing +X; missing rows
// stay zero. WorldOfCanonical maps poses in that frame (e.g. a model's output rows) back to the
// clip's world frame in place.
PoseMatrix CanonicalWindowPoses(const GapWindow& window);
void WorldOfCanonical(const GapWindow& window, PoseMatrix* poses);
// The velocity rows of a window from its pose rows, before_context and after_target, as the
// windows of a clip get them: the context rows' (t-1, t), the first one's (t, t+1) when there is
// no frame before it, the target's (b, b+1) when there is a frame after it; the rest zero.
void SetWindowVelocities(GapWindow* window);

// Pose-space interpolation between two poses (docs/fill.md): `missing` rows with weights
// w = k / (missing + 1), k = 1..missing: trajectory (x, z) and root-space joint positions
// LERPed, trajectory yaw along the shorter arc, root-space joint orientations SLERPed (6D ->
// Gram-Schmidt -> quaternion -> Slerp -> 6D).
PoseMatrix InterpolatePoses(const double* pose_a, const double* pose_b, int joints, int missing);
// The interpolation baseline as a PoseFiller: InterpolatePoses of each window's rows a and b
// (piecewise through the window's keys when it has some).
PoseFiller InterpolationFiller();

// What a filler's output becomes with `window`'s control: the key rows replaced by the
// window's (input) poses, and with root_given the ground position (columns 0-1) of the other
// rows by the window's root path, and its facing (2-3) where facing_pinned says so; elsewhere
// the filler's own facing stands (a model is given the path's facing as input and follows it).
// `generated` = the window's missing rows, world frame.
void ApplyKnownRows(const GapWindow& window, PoseMatrix* generated);
// FacingDefined (dataio/features.h) of every row of `poses`, for FillControl.
std::vector<char> FacingDefinedFrames(const PoseMatrix& poses, const FeatureRig& rig);

// BVH interpolation baseline, in place: for each gap, frame a + k (k = 1..missing) gets per
// joint the Slerp of the local rotations of frames a and b with weight k / (b - a) and the
// LERP of every position channel; Euler angles in each joint's channel order, continuous from
// frame a on. Other frames are not touched.
void InterpolateMotionGaps(Motion* motion, const std::vector<Gap>& gaps);

}  // namespace silk
