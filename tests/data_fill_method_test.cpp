// The path a model's predictions take in `silk eval` (lib/eval/methods.h FillBenchmarkMethod:
// benchmark window -> BVH motion -> FillClips, the call of silk fill -> local rotations),
// checked on LaFAN1-partial with fillers whose answer is known: the true poses (an oracle) must
// score ~0, and pose-space interpolation must land near the interpolation baseline of the
// metrics code.

#include <gtest/gtest.h>

#include <cstdio>

#include "dataio/bvh.h"
#include "dataio/ik.h"
#include "lib/eval/lafan1.h"
#include "tests/lafan1_test_util.h"
#include "lib/eval/methods.h"
#include "lib/eval/metrics.h"

namespace silk {
namespace {


TEST(FillerBenchmarkMethod, TruePosesScoreZeroAndInterpolationMatchesTheBaseline) {
  const Benchmark& benchmark = test::LaFan1PartialBenchmark();
  const Skeleton skeleton = ReadBvhFile(benchmark.test_files.at(0)).skeleton;
  FeatureRig rig;  // LaFAN1: the Hips (joint 0), forward +Y
  rig.pelvis = 0;
  rig.forward.axis = 1;
  rig.forward.sign = 1;
  const double frame_time = 1.0 / 30.0;
  const int n = 15;

  // The oracle finds each window's true poses by the order of the calls: predict_batch hands
  // the filler the windows in the order EvaluateMethod gives them.
  std::vector<const BenchmarkWindow*> order;
  FillMethod oracle_fill;
  oracle_fill.filler_rig = rig;
  oracle_fill.filler = [&](const std::vector<GapWindow>& windows,
                           std::vector<PoseMatrix>* generated) {
        ASSERT_EQ(windows.size(), order.size());
        for (size_t i = 0; i < windows.size(); ++i) {
          const PoseMatrix truth =
              BenchmarkWindowPoses(benchmark.stats.skeleton, *order[i], rig, 10 + n);
          (*generated)[i] = truth.block(10, 0, n, truth.cols());
        }
      };
  Method oracle = FillBenchmarkMethod(oracle_fill, nullptr, skeleton, benchmark.stats.skeleton,
                                      frame_time, IkMode::kLegs, "oracle");
  auto batch = oracle.predict_batch;
  oracle.predict_batch = [&, batch](const std::vector<const BenchmarkWindow*>& windows, int length,
                                    std::vector<LocalClip>* predictions) {
    order = windows;
    batch(windows, length, predictions);
  };
  const MetricResult truth = EvaluateMethod(benchmark, oracle, n);
  std::printf("  oracle through poses + IK: L2Q %.2e  L2P %.2e  NPSS %.2e\n", truth.l2q, truth.l2p,
              truth.npss);
  EXPECT_LT(truth.l2p, 1e-4);
  EXPECT_LT(truth.l2q, 1e-4);
  EXPECT_LT(truth.npss, 1e-6);

  FillMethod interp_fill;
  interp_fill.filler = InterpolationFiller();
  interp_fill.filler_rig = rig;
  const Method interp = FillBenchmarkMethod(interp_fill, nullptr, skeleton,
                                            benchmark.stats.skeleton, frame_time, IkMode::kLegs,
                                            "pose interp");
  const MetricResult ours = EvaluateMethod(benchmark, interp, n);
  const MetricResult baseline = EvaluateMethod(benchmark, InterpolationMethod(), n);
  std::printf("  pose-space interpolation L2P %.4f vs baseline %.4f; L2Q %.4f vs %.4f\n", ours.l2p,
              baseline.l2p, ours.l2q, baseline.l2q);
  EXPECT_NEAR(ours.l2p, baseline.l2p, 0.25 * baseline.l2p);
  EXPECT_NEAR(ours.l2q, baseline.l2q, 0.25 * baseline.l2q);
}

}  // namespace
}  // namespace silk
