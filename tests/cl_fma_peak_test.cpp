// The FMA peak loop of `silk bench` (cl_kernels/peak.cl, FmaPeakRun in lib/eval/speed_bench.h)
// against a double-precision run of the same recurrence: each item's sum shows that every chain
// did every one of its multiply-adds, so that FmaPeakFlops counts work the device did.

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "lib/eval/speed_bench.h"
#include "tests/cl_harness.h"

namespace silk {
namespace {

using test::Rt;

// Item `item`'s sum over kFmaPeakChains chains x 16 lanes of `iterations` steps of
// acc = acc * scale + shift from acc = 1e-3 (item + chain).
double ReferenceSum(int item, int iterations, double scale, double shift) {
  double sum = 0;
  for (int c = 0; c < kFmaPeakChains; ++c) {
    double acc = static_cast<double>(1e-3f * static_cast<float>(item + c));
    for (int i = 0; i < iterations; ++i) acc = acc * scale + shift;
    sum += 16 * acc;
  }
  return sum;
}

TEST(FmaPeak, EveryItemDoesEveryMultiplyAdd) {
  const int items = 37;
  for (const int iterations : {1, 2, 1000, 4096}) {
    // float's nearest values of the scale and shift, as the kernel receives them
    const float scale = 0.999f, shift = 1e-3f;
    const std::vector<float> got = FmaPeakRun(Rt(), items, iterations, scale, shift);
    ASSERT_EQ(got.size(), static_cast<size_t>(items));
    double worst = 0;
    for (int item = 0; item < items; ++item) {
      const double want = ReferenceSum(item, iterations, scale, shift);
      worst = std::max(worst, std::abs(got[item] - want) / std::abs(want));
      // One iteration fewer or more moves the sum by 1.7e-5 (4096 iterations, near the fixed
      // point 1) to 6e-4 (1000) of itself; float rounding stays near 5e-7.
      EXPECT_NEAR(got[item], want, 3e-6 * std::abs(want)) << "item " << item << ", " << iterations;
    }
    test::Report("iterations " + std::to_string(iterations), worst);
  }
  EXPECT_DOUBLE_EQ(FmaPeakFlops(37, 1000), 37.0 * 1000 * kFmaPeakChains * 16 * 2);
}

}  // namespace
}  // namespace silk
