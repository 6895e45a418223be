// silk eval scores what silk fill writes: the model rows of the LaFAN1 table come from the same
// call (FillClips, lib/fill/fill_clip.h). Test windows of LaFAN1-partial go through eval's
// model method (batched, as silk eval runs it) and, written as BVH files, through the silk
// executable's `fill` with the matching options; the joint positions of every generated frame
// must agree.

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "dataio/bvh.h"
#include "dataio/fk.h"
#include "lib/eval/lafan1.h"
#include "lib/eval/methods.h"
#include "lib/fill/inbetweener.h"
#include "tests/cli_harness.h"
#include "tests/lafan1_test_util.h"
#include "tests/test_util.h"

namespace silk {
namespace {

const std::string kModel = std::string(SILK_SOURCE_DIR) + "/models/silk-small-lafan1.safetensors";


struct Case {
  const char* name;
  int length;
  EvalCondition condition;
  bool foot_lock;
  std::string fill_options;  // what silk fill is given for the same request
};

void ExpectEvalEqualsFill(const Case& c) {
  const Benchmark& benchmark = test::LaFan1PartialBenchmark();
  const Motion first = ReadBvhFile(benchmark.test_files.at(0));
  auto model = std::make_shared<Inbetweener>(kModel);
  const Method method =
      ModelBenchmarkMethod(model, FillMethod(), first.skeleton, benchmark.stats.skeleton,
                           first.frame_time, IkMode::kLegs, "model", c.condition, c.foot_lock);
  const int n = c.length;
  const size_t count = benchmark.windows.size();
  const std::vector<const BenchmarkWindow*> windows = {
      &benchmark.windows[0], &benchmark.windows[count / 2], &benchmark.windows[count - 1]};
  std::vector<LocalClip> predictions(windows.size());
  for (LocalClip& p : predictions) p.Resize(n, first.skeleton.joint_count());
  method.predict_batch(windows, n, &predictions);

  const std::filesystem::path dir = test::FreshTestDir(std::string("eval_fill_") + c.name);
  const int used = kContextFrames + n + 2;
  for (size_t i = 0; i < windows.size(); ++i) {
    const std::string in = (dir / ("window" + std::to_string(i) + ".bvh")).string();
    const std::string out = (dir / ("filled" + std::to_string(i) + ".bvh")).string();
    WriteBvhFile(in, BenchmarkWindowMotion(first.skeleton, benchmark.stats.skeleton, *windows[i],
                                           used, first.frame_time));
    const test::ShellResult r = test::RunShell(
        "$SILK fill " + in + " --gap 9:" + std::to_string(kContextFrames + n) + " --model " +
            kModel + " " + c.fill_options + " -o " + out,
        (dir / "stderr.txt").string());
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const Motion filled = ReadBvhFile(out);
    const GlobalClip eval = ForwardKinematics(benchmark.stats.skeleton, predictions[i], 0, n);
    double worst = 0;
    for (int k = 0; k < n; ++k) {
      const GlobalPose fill = GlobalPoseOf(filled, kContextFrames + k);
      for (int j = 0; j < first.skeleton.joint_count(); ++j)
        worst = std::max(worst, (fill.position[j] - eval.position(k, j)).norm());
    }
    // The BVH text's rounding and the batch's (one window against three): far below a cm,
    // where any difference in the steps would show.
    EXPECT_LT(worst, 0.01) << c.name << " window " << i << " (" << windows[i]->file << " frame "
                           << windows[i]->start << "): eval and fill differ by " << worst
                           << " cm";
  }
}

TEST(EvalScoresWhatFillWrites, Defaults) {
  ExpectEvalEqualsFill({"defaults", 15, EvalCondition(), false, ""});
}

TEST(EvalScoresWhatFillWrites, KeyRootPathAndFootLock) {
  EvalCondition condition;
  condition.key_mid = true;
  condition.root_keep = true;
  ExpectEvalEqualsFill({"control", 30, condition, true,
                        ("--key " + std::to_string(kContextFrames + KeyIndexOf(30)) +
                         " --root keep --foot-lock auto")});
}

}  // namespace
}  // namespace silk
