#pragma once

// Filling a clip of another rig with a model (docs/retargeting.md, "Filling through the map"):
// each gap's given frames are sampled at the model's frame rate, retargeted onto the model's
// skeleton and filled there; the generated frames are sampled back at the clip's own frame
// times and retargeted onto the clip's rig. The frames outside the gaps and the keys are the
// input's bit for bit. Where the round trip of a given frame misses the input (joints the map
// leaves out, a resampled spine), the difference at the gap's given frames is blended across
// the gap, so that the fill meets them exactly; joints no slot names are interpolated in their
// parent's frame between the given frames.

#include <string>
#include <vector>

#include "dataio/joint_map.h"
#include "dataio/retarget.h"
#include "dataio/skeleton.h"
#include "lib/model/model_io.h"
#include "lib/windows/gaps.h"

namespace silk {

class Inbetweener;

// ModelRigProfile and ModelFramesPerSecond (lib/model/model_io.h) of a loaded model.
RigProfile ModelRigProfile(const Inbetweener& model);
double ModelFramesPerSecond(const Inbetweener& model);

// One input rig and one model rig, both ways.
struct RigBridge {
  Retargeter to_model;
  Retargeter to_input;
  double model_fps = 30;
  RigBridge(const RigProfile& input, const RigProfile& model, double fps)
      : to_model(input, model), to_input(model, input), model_fps(fps) {}
};

// What the fill keeps (the FillControl of the input rig): keys (input frames), the root path
// (--root keep), planted feet on the model's rig (its foot joints; contact thresholds in the
// input's units).
struct ThroughMapControl {
  std::vector<int> keys;
  bool root_keep = false;
  bool foot_lock = false;
  ContactThresholds contacts;
};

// Fills the gaps (validated against the clip) of `motion` in place: `filler` (a model on the
// model's skeleton, rig `model_rig`) sees windows of the model's skeleton; `model_chains` are
// its IK chains for BVH channels. Throws a one-line silk::Error, leaving `motion` as it was,
// when a gap lacks the context the model's frame rate needs (10 model frames before its start).
void FillMotionThroughMap(Motion* motion, const RigBridge& bridge, const FeatureRig& model_rig,
                          const std::vector<Gap>& gaps, const PoseFiller& filler,
                          const std::vector<IkChain>& model_chains,
                          const ThroughMapControl& control = {});

// "mapped 21 joints of rig (Bandai Namco names) onto the model's 22; unmapped: joint_Root" —
// the stderr line of `silk fill` and `silk eval`.
// `other` names the other side ("model", "target") and `unmapped` what becomes of the input's
// unmapped joints ("interpolated", "dropped").
std::string DescribeMapping(const JointMap& input_map, const Skeleton& input,
                            const JointMap& model_map, const Skeleton& model,
                            const std::string& other = "model",
                            const std::string& unmapped = "interpolated");

}  // namespace silk
