#pragma once

// A picture of a clip for `silk draw`: stick figures of chosen frames side by side, one row per
// clip (e.g. the model's fill, the interpolation, the original), the generated frames of each
// gap in colour. Plain SVG; see docs/fill.md ("Looking at a result").

#include <string>
#include <vector>

#include "dataio/skeleton.h"
#include "lib/windows/gaps.h"

namespace silk {

struct PoseStripRow {
  std::string label;     // drawn left of the row, e.g. the file name
  const Motion* motion;  // not owned
};

struct PoseStripOptions {
  int first = 0;          // first frame drawn
  int last = 0;           // last frame drawn (inclusive)
  int every = 1;          // draw frames first, first + every, ...; the gaps' keyframes always
  std::vector<Gap> gaps;  // frames a+1..b-1 of each are "generated" (blue), a and b keyframes
  std::vector<int> keys;  // keys inside the gaps (silk fill --key): red like a and b, always drawn
  int figure_height = 150;  // pixels from the lowest to the highest joint of the whole strip
  std::string title;
};

// The frames drawn: first, first + every, ... up to last, plus every gap's a and b inside
// [first, last]; sorted, no repeats.
std::vector<int> PoseStripFrames(const PoseStripOptions& options);

// The SVG. View: Y is up (the BVH convention); the horizontal axis is the first row's mean
// facing over the drawn frames (DetectFeatureRig's pelvis forward axis, projected on the
// ground), so the character is seen from its side, facing right; without a detectable rig the
// root's horizontal travel from the first to the last drawn frame (world X when either is under
// 1e-6). Each figure is drawn about its own root (the travel is not
// added), all rows at one scale, a ground line at the lowest joint. Bones are lines from each
// joint to its parent (end sites are not drawn). Throws silk::Error for no rows, an empty or
// reversed range, a frame past a clip's end, every < 1, more than 500 figures per row, or
// rows whose skeletons differ in joint count.
std::string PoseStripSvg(const std::vector<PoseStripRow>& rows, const PoseStripOptions& options);

}  // namespace silk
