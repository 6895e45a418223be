#pragma once

// Scoring a model on clips of another rig than its own (`silk eval --data DIR --model M` when
// DIR's skeleton is not M's; docs/retargeting.md, "Scores on other rigs"): every clip is cut
// into the LaFAN1 protocol's windows (65 frames every 40, at the model's frame rate, so 260
// every 160 at 120 fps), and each window's gap (10 context frames, then the transition, then
// the keyframe) is filled by interpolation, zero velocity and the model through the joint map,
// exactly as `silk fill` fills it (FillMotionThroughMap). The error is the mean distance of
// every joint of the clip's own rig from the truth over the transition frames, in the clip's
// units.

#include <functional>
#include <string>
#include <vector>

#include "dataio/joint_map.h"
#include "lib/fill/fill_clip.h"
#include "lib/fill/through_map.h"

namespace silk {

struct OtherRigEvalOptions {
  std::vector<int> lengths{5, 15, 30, 45};  // transitions, in model frames
  int window = 65;                          // model frames
  int offset = 40;
  bool foot_lock = false;                   // also score the model with --foot-lock auto
  std::string joint_map;                    // a map file for every clip; empty: FindJointMap
  std::function<void(const std::string&)> progress;  // one line per file, or nothing
};

struct OtherRigScores {
  std::string name;
  std::vector<double> error;  // per length: mean joint distance (clip units)
};

struct OtherRigEval {
  int files = 0;
  int windows = 0;
  std::string mapping;  // DescribeMapping of the first clip
  std::vector<OtherRigScores> methods;  // zero velocity, interpolation, the model (+ foot lock)
};

// Each window's gap is filled by FillClip with `method` (its model, end correction and mirror
// average), the request silk fill makes, the rig profiled from the take outside the gap.
OtherRigEval EvaluateOnOtherRig(const std::vector<std::string>& files, const FillMethod& method,
                                const std::string& model_name,
                                const OtherRigEvalOptions& options);

}  // namespace silk
