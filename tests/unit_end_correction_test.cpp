// CorrectToKnownRows (lib/fill/inbetweener.h): the model's error at the given rows, blended
// linearly between them, against a reference written out here, on hand-built windows.

#include <gtest/gtest.h>

#include <random>
#include <string>

#include "lib/fill/inbetweener.h"
#include "lib/util/error.h"
#include "lib/windows/gaps.h"

namespace silk {
namespace {

// Gap 20:30 (rows 0..19: context 0..9, missing 10..18, target 19), `cols` columns of random
// "truth" and a model output that misses it by random errors.
struct Case {
  GapWindow window;
  PoseMatrix truth, output;
};

Case MakeCase(std::vector<int> keys, unsigned seed, int cols = 7) {
  Case c;
  c.window.gap = Gap{20, 30};
  c.window.keys = std::move(keys);
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  c.truth = PoseMatrix(20, cols);
  c.output = PoseMatrix(20, cols);
  for (int r = 0; r < 20; ++r)
    for (int k = 0; k < cols; ++k) {
      c.truth(r, k) = normal(rng);
      c.output(r, k) = c.truth(r, k) + 0.1 * normal(rng);
    }
  c.window.poses = c.truth;
  return c;
}

TEST(EndCorrection, BlendsTheErrorsAtTheStartAndTargetKeyframes) {
  Case c = MakeCase({}, 1);
  ASSERT_EQ(c.window.target_row(), 19);
  PoseMatrix generated = c.output.middleRows(10, 9);
  CorrectToKnownRows(c.window, c.truth, c.output, &generated);
  for (int t = 10; t <= 18; ++t) {
    const double a = (t - 9) / 10.0;
    for (int k = 0; k < 7; ++k) {
      const double expected = c.output(t, k) + (1 - a) * (c.truth(9, k) - c.output(9, k)) +
                              a * (c.truth(19, k) - c.output(19, k));
      EXPECT_NEAR(generated(t - 10, k), expected, 1e-14) << t << " " << k;
    }
  }
}

TEST(EndCorrection, KeysSplitTheGapIntoPiecesOfTheirOwn) {
  // Key frame 25 = row 14: rows 10..13 blend rows 9 and 14, rows 15..18 rows 14 and 19.
  Case c = MakeCase({25}, 2);
  ASSERT_TRUE(c.window.is_key_row(14));
  PoseMatrix generated = c.output.middleRows(10, 9);
  CorrectToKnownRows(c.window, c.truth, c.output, &generated);
  auto error = [&](int r, int k) { return c.truth(r, k) - c.output(r, k); };
  for (int t = 10; t <= 18; ++t) {
    if (t == 14) continue;  // the key's own row: ApplyKnownRows replaces it
    const int lo = t < 14 ? 9 : 14, hi = t < 14 ? 14 : 19;
    const double a = static_cast<double>(t - lo) / (hi - lo);
    for (int k = 0; k < 7; ++k)
      EXPECT_NEAR(generated(t - 10, k),
                  c.output(t, k) + (1 - a) * error(lo, k) + a * error(hi, k), 1e-14)
          << t << " " << k;
  }
}

TEST(EndCorrection, AnOutputOffByOneConstantIsCorrectedExactly) {
  Case c = MakeCase({23, 27}, 3);
  Eigen::RowVectorXd offset(7);
  offset << 0.5, -2.0, 0.25, 3.0, -0.125, 1.0, 0.0;
  for (int r = 0; r < 20; ++r) c.output.row(r) = c.truth.row(r) + offset;
  PoseMatrix generated = c.output.middleRows(10, 9);
  CorrectToKnownRows(c.window, c.truth, c.output, &generated);
  for (int t = 10; t <= 18; ++t) {
    // The keys' own rows stay the output's (ApplyKnownRows replaces them with the keys).
    const PoseMatrix& expected = c.window.is_key_row(t) ? c.output : c.truth;
    for (int k = 0; k < 7; ++k) EXPECT_NEAR(generated(t - 10, k), expected(t, k), 1e-14) << t;
  }
}

TEST(EndCorrection, ShapesThatDoNotAgreeAreRefused) {
  Case c = MakeCase({}, 4);
  PoseMatrix short_rows = c.output.middleRows(10, 8);
  EXPECT_THROW(CorrectToKnownRows(c.window, c.truth, c.output, &short_rows), Error);
  PoseMatrix generated = c.output.middleRows(10, 9);
  const PoseMatrix narrow = c.output.leftCols(6);
  EXPECT_THROW(CorrectToKnownRows(c.window, c.truth, narrow, &generated), Error);
}

}  // namespace
}  // namespace silk
