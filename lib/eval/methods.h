#pragma once

// The LaFAN1 benchmark's methods that fill windows with silk's pose fillers (the model, the
// interpolation of lib/windows/gaps.h) the way `silk fill` fills a BVH.

#include <memory>
#include <string>
#include <vector>

#include "dataio/ik.h"
#include "lib/eval/metrics.h"
#include "lib/fill/inbetweener.h"

namespace silk {

// A pose filler as a benchmark method (lib/eval/metrics.h): each window's frames become poses
// (through FK with the benchmark's constant offsets, features of `rig`), the filler fills the
// gap (all windows of a length in one call), and the prediction is scored as a user receives
// it: reconstructed to local rotations and root position through analytic IK on `ik_chains`
// of `skeleton` (the test files' skeleton), as `silk fill` writes a BVH.
// With `condition` the filler's windows hold the key / the ground truth's root path
// (FillControl), and with `foot_lock` the generated rows go through LockFeet (the skeleton's
// FindFootJoints, default thresholds) before the IK.
Method PoseFillerBenchmarkMethod(PoseFiller filler, const FeatureRig& rig, const Skeleton& skeleton,
                                 const BenchmarkSkeleton& fk_skeleton,
                                 const std::vector<IkChain>& ik_chains, const std::string& name,
                                 const EvalCondition& condition = {}, bool foot_lock = false);

// Poses (PoseOfGlobal layout) of frames 0 .. frames-1 of a benchmark window.
PoseMatrix BenchmarkWindowPoses(const BenchmarkSkeleton& fk_skeleton, const BenchmarkWindow& window,
                                const FeatureRig& rig, int frames);

// The model as a benchmark method: PoseFillerBenchmarkMethod of its filler, after checking
// that `skeleton` suits the model.
Method ModelBenchmarkMethod(std::shared_ptr<Inbetweener> model, const Skeleton& skeleton,
                            const BenchmarkSkeleton& fk_skeleton,
                            const std::vector<IkChain>& ik_chains, const std::string& name,
                            const EvalCondition& condition = {}, bool foot_lock = false);

}  // namespace silk
