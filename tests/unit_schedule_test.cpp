// The Noam learning-rate schedule (lib/compute/optimizer.h) against lafan1-benchmark.md 6.9
// and 4.6.

#include <gtest/gtest.h>

#include <cmath>

#include "lib/compute/optimizer.h"

namespace silk {
namespace {

// TST: base 0.0625, W 8000, lr = base * min(s^-0.5, s W^-1.5); our form has
// factor * d_model^-0.5 in place of base, so factor = 0.0625 * sqrt(d_model).
TEST(NoamSchedule, MatchesTheTstNumbersOfSection69) {
  for (const int d_model : {64, 256, 1024}) {
    const double factor = 0.0625 * std::sqrt(static_cast<double>(d_model));
    const struct {
      int64_t step;
      double lr;
    } expected[] = {{1, 8.7346405e-8},
                    {4000, 3.4938562e-4},
                    {8000, 6.9877124e-4},
                    {16000, 4.9410588e-4},
                    {100000, 1.9764235e-4}};
    for (const auto& e : expected)
      EXPECT_NEAR(NoamLearningRate(factor, d_model, e.step, 8000), e.lr, 2e-7 * e.lr)
          << "d_model " << d_model << " step " << e.step;
  }
}

TEST(NoamSchedule, HandComputedVaswaniForm) {
  // d_model 1024, W 4000, factor 1: peak 1024^-0.5 * 4000^-0.5 = 4.9410588e-4 (section 4.6).
  EXPECT_NEAR(NoamLearningRate(1.0, 1024, 4000, 4000), 4.9410588e-4, 1e-11);
  // small preset, factor 0.5, warmup 1000: s = 10 -> 0.5/16 * 10/1000^1.5 = 9.8821177e-6;
  // s = 4000 -> 0.5/16 / sqrt(4000) = 4.9410588e-4.
  EXPECT_NEAR(NoamLearningRate(0.5, 256, 10, 1000), 9.8821177e-6, 1e-13);
  EXPECT_NEAR(NoamLearningRate(0.5, 256, 4000, 1000), 4.9410588e-4, 1e-11);
  EXPECT_EQ(NoamLearningRate(0.5, 256, 0, 1000), 0.0);  // torch's LambdaLR at s = 0
  // Linear warm-up, then s^-0.5 decay: rises until warmup, falls after.
  EXPECT_LT(NoamLearningRate(0.5, 256, 999, 1000), NoamLearningRate(0.5, 256, 1000, 1000));
  EXPECT_GT(NoamLearningRate(0.5, 256, 1000, 1000), NoamLearningRate(0.5, 256, 1001, 1000));
  EXPECT_THROW(NoamLearningRate(0.5, 0, 10, 1000), Error);
  EXPECT_THROW(NoamLearningRate(0.5, 256, 10, 0), Error);
}

TEST(CooldownSchedule, FallsLinearlyOverTheLastStepsOfTheRun) {
  // A run of 10 steps with the last 4 cooling down: 1 up to step 6, then 4/4 3/4 2/4 1/4.
  const double expected[] = {1, 1, 1, 1, 1, 1, 1.0, 0.75, 0.5, 0.25};
  for (int64_t s = 1; s <= 10; ++s) EXPECT_EQ(CooldownFactor(s, 10, 4), expected[s - 1]) << s;
  EXPECT_EQ(CooldownFactor(11, 10, 4), 0.0);  // past the run's end: no update
  for (int64_t s = 1; s <= 10; ++s) EXPECT_EQ(CooldownFactor(s, 10, 0), 1.0) << s;  // none
  for (int64_t s = 1; s <= 10; ++s) EXPECT_EQ(CooldownFactor(s, 10, 10), (11.0 - s) / 10) << s;
  EXPECT_THROW(CooldownFactor(1, 10, -1), Error);
}

}  // namespace
}  // namespace silk
