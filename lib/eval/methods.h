#pragma once

// The LaFAN1 benchmark's methods that fill windows the way `silk fill` fills a BVH: through the
// same call (FillClips, lib/fill/fill_clip.h), with the model, a pose filler or interpolation.

#include <memory>
#include <string>
#include <vector>

#include "dataio/ik.h"
#include "lib/eval/metrics.h"
#include "lib/fill/fill_clip.h"
#include "lib/fill/inbetweener.h"

namespace silk {

// The BVH motion of a benchmark window's frames 0 .. frames-1: `skeleton` (the test files')
// with the benchmark's constant offsets (what the metrics' FK uses) and `frame_time`; channels
// from the window's local rotations and root positions.
Motion BenchmarkWindowMotion(const Skeleton& skeleton, const BenchmarkSkeleton& fk_skeleton,
                             const BenchmarkWindow& window, int frames, double frame_time);

// A fill method as a benchmark method: each window becomes BenchmarkWindowMotion (frames up to
// the one after the target, which feeds the target's velocity), FillClips fills its gap (all
// windows of a length in one call) with the request silk fill would make: with `condition` the
// key / the ground truth's root path (--key, --root keep), with `foot_lock` --foot-lock auto,
// the reconstruction's IK on `ik`. The prediction is the filled motion's local rotations and
// root position: what a user receives.
// `keep_alive` holds what `method` points to (the model) as long as the Method exists.
Method FillBenchmarkMethod(const FillMethod& method, std::shared_ptr<void> keep_alive,
                           const Skeleton& skeleton, const BenchmarkSkeleton& fk_skeleton,
                           double frame_time, IkMode ik, const std::string& name,
                           const EvalCondition& condition = {}, bool foot_lock = false);

// Poses (PoseOfGlobal layout) of frames 0 .. frames-1 of a benchmark window.
PoseMatrix BenchmarkWindowPoses(const BenchmarkSkeleton& fk_skeleton, const BenchmarkWindow& window,
                                const FeatureRig& rig, int frames);

// The model as a benchmark method, with its end correction and mirror average as `method`
// says (method.model is set to `model`): FillBenchmarkMethod, after checking that `skeleton`
// suits the model.
Method ModelBenchmarkMethod(std::shared_ptr<Inbetweener> model, FillMethod method,
                            const Skeleton& skeleton, const BenchmarkSkeleton& fk_skeleton,
                            double frame_time, IkMode ik, const std::string& name,
                            const EvalCondition& condition = {}, bool foot_lock = false);

}  // namespace silk
