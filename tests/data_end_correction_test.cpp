// The end correction (docs/fill.md, "End correction") on real motion: the shipped model's gaps
// in a held-out LaFAN1 take (walk4_subject1, a validation take of its training), with and
// without it. The frames next to the given ones move closer to the truth; over whole gaps it
// helps short ones here (over the benchmark's validation windows it helped at 5 to 45 frames,
// docs/fill.md; on this take's 30-frame gaps the mean moves the other way by about 2 %).

#include <gtest/gtest.h>

#include <cstdio>
#include <string>
#include <vector>

#include "dataio/bvh.h"
#include "dataio/features.h"
#include "lib/fill/inbetweener.h"
#include "lib/windows/gaps.h"

namespace silk {
namespace {

const std::string kTake = std::string(SILK_SHARED_DATA) + "/lafan1/walk4_subject1.bvh";
const std::string kShipped = std::string(SILK_SOURCE_DIR) + "/models/silk-small-lafan1.safetensors";

// Mean distance (file units) of the generated joints from the truth, over every joint of every
// generated frame of `gaps`; `first_only`: the first generated frame of each gap only.
double MeanJointError(Inbetweener& model, const Motion& motion, const std::vector<Gap>& gaps,
                      bool first_only) {
  const std::vector<GapWindow> windows = GapWindowsOf(motion, model.rig(), gaps);
  std::vector<PoseMatrix> generated;
  model.Predict(windows, &generated);
  const PoseMatrix truth = PosesOf(motion, model.rig());
  const int joints = motion.skeleton.joint_count();
  double sum = 0;
  long count = 0;
  for (size_t g = 0; g < gaps.size(); ++g) {
    const int frames = first_only ? 1 : static_cast<int>(generated[g].rows());
    for (int m = 0; m < frames; ++m) {
      const int f = gaps[g].a + 1 + m;
      for (int j = 0; j < joints; ++j) {
        sum += (WorldJointPosition(generated[g].row(m).data(), joints, j) -
                WorldJointPosition(truth.row(f).data(), joints, j))
                   .norm();
        ++count;
      }
    }
  }
  return sum / count;
}

TEST(EndCorrection, BringsTheShippedModelsGapsCloserToTheTruth) {
  const Motion motion = ReadBvhFile(kTake);
  Inbetweener model(kShipped);
  ASSERT_TRUE(model.end_correction());  // on unless turned off
  for (int length : {5, 15, 30}) {
    std::vector<Gap> gaps;
    for (int a = 20; a + length + 1 < motion.frame_count && gaps.size() < 24; a += 200)
      gaps.push_back(Gap{a, a + length + 1});
    model.set_end_correction(false);
    const double raw = MeanJointError(model, motion, gaps, false);
    const double raw_first = MeanJointError(model, motion, gaps, true);
    model.set_end_correction(true);
    const double corrected = MeanJointError(model, motion, gaps, false);
    const double corrected_first = MeanJointError(model, motion, gaps, true);
    std::printf("%d frames, %zu gaps: mean joint error %.3f -> %.3f cm, first frame %.3f -> %.3f\n",
                length, gaps.size(), raw, corrected, raw_first, corrected_first);
    // Closer at the first generated frame at every length, by more than 5 % at 5 frames. The
    // gain is the model's own error at the given rows, which shrinks as the shipped model
    // trains (at 30 frames 28 % with the step-16,500 model, 22 % at 36,000, 12 % at 44,000,
    // 9.6 % at 56,000, 4.0 % at 78,000; docs/fill.md), so a fixed margin at 15 and 30 frames
    // would be a bound on the model, not on the correction.
    EXPECT_LT(corrected_first, raw_first) << length;
    if (length == 5) {
      EXPECT_LT(corrected_first, 0.95 * raw_first);
      EXPECT_LT(corrected, 0.95 * raw);
    }
    EXPECT_LT(corrected, 1.05 * raw) << length;
  }
}

}  // namespace
}  // namespace silk
