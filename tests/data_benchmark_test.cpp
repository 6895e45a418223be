// The LaFAN1-partial benchmark on the real files in SILK_SHARED_DATA/lafan1 (train subjects
// 1-4, test subject 5; ../shared/data/README.md): window counts, statistics, conventions and
// the two baselines.

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>

#include "lib/eval/lafan1.h"
#include "lib/eval/metrics.h"

namespace silk {
namespace {

const std::string kFolder = std::string(SILK_SHARED_DATA) + "/lafan1";
constexpr int kLengths[] = {5, 15, 30, 45};

class LafanPartial : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const auto start = std::chrono::steady_clock::now();
    BenchmarkOptions options;
    options.folders = {kFolder};
    benchmark_ = std::make_unique<Benchmark>(LoadBenchmark(options));
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::printf("loaded %zu train + %zu test files, %zu test windows in %.1f s\n",
                benchmark_->train_files.size(), benchmark_->test_files.size(),
                benchmark_->windows.size(), seconds);
  }
  static void TearDownTestSuite() { benchmark_.reset(); }
  static std::unique_ptr<Benchmark> benchmark_;
};
std::unique_ptr<Benchmark> LafanPartial::benchmark_;

TEST_F(LafanPartial, SelectsTheSubjectsAndCutsTheReadmeWindowCount) {
  const Benchmark& b = *benchmark_;
  ASSERT_EQ(b.train_files.size(), 24u);
  ASSERT_EQ(b.test_files.size(), 3u);
  EXPECT_NE(b.test_files[0].find("fallAndGetUp1_subject5.bvh"), std::string::npos);
  EXPECT_NE(b.test_files[1].find("ground1_subject5.bvh"), std::string::npos);
  EXPECT_NE(b.test_files[2].find("obstacles1_subject5.bvh"), std::string::npos);
  for (const std::string& f : b.train_files) {
    const int s = SubjectOfFileName(f);
    EXPECT_TRUE(s >= 1 && s <= 4) << f;
  }
  EXPECT_EQ(b.windows.size(), 376u);  // 125 + 117 + 134
  EXPECT_EQ(b.windows[124].file, "fallAndGetUp1_subject5.bvh");
  EXPECT_EQ(b.windows[124].start, 124 * 40);
  EXPECT_EQ(b.windows[125].file, "ground1_subject5.bvh");
  EXPECT_EQ(b.windows[125].start, 0);
  for (const BenchmarkWindow& w : b.windows) ASSERT_EQ(w.local.frame_count, 65);
}

TEST_F(LafanPartial, StatisticsAreCentredAndFaceX) {
  const BenchmarkStats& s = benchmark_->stats;
  ASSERT_EQ(s.position_mean.size(), 66u);
  // 110,313 train frames: every file's 50/20 window count, summed.
  EXPECT_GT(s.window_count, 5000);
  EXPECT_EQ(s.frame_count, 50LL * s.window_count);
  EXPECT_NEAR(s.position_mean[0], 0.0, 1e-9);
  EXPECT_NEAR(s.position_mean[2], 0.0, 1e-9);
  EXPECT_GT(s.position_mean[1], 60.0);  // hips height, cm
  EXPECT_LT(s.position_mean[1], 100.0);
  EXPECT_GT(s.position_std[0], s.position_std[2]);
  for (int j = 0; j < 22; ++j) EXPECT_GT(s.position_std[3 * j], s.position_std[3 * j + 2]) << j;
  // Offsets of the first train window (dance1_subject1) equal the spec's table (1.2) to the
  // ~1e-5 cm by which the files' OFFSETs differ from each other.
  EXPECT_NEAR((s.skeleton.offsets[2] - Vec3(43.5, -0.000042, 0.00001)).norm(), 0.0, 1e-4);
  EXPECT_NEAR((s.skeleton.offsets[21] - Vec3(25.199762, 0.000123, 0.000432)).norm(), 0.0, 1e-4);
  std::printf("root mean (%.6f, %.6f, %.6f) std (%.6f, %.6f, %.6f) over %d windows\n",
              s.position_mean[0], s.position_mean[1], s.position_mean[2], s.position_std[0],
              s.position_std[1], s.position_std[2], s.window_count);
}

TEST_F(LafanPartial, WindowsFaceXAtFrame9AndGroundTruthIsSignContinuous) {
  const Benchmark& b = *benchmark_;
  int flips = 0;
  for (const BenchmarkWindow& w : b.windows) {
    const Vec3 forward = w.local.rotation(9, 0) * Vec3::UnitY();
    ASSERT_NEAR(forward.z(), 0.0, 1e-9);
    ASSERT_GT(forward.x(), 0.0);
    double mean_x = 0.0;
    for (const Vec3& p : w.local.root_positions) mean_x += p.x();
    ASSERT_NEAR(mean_x / 65, 0.0, 1e-9);
    // Global quaternions from frame 9 on are continuous, so the metric's sign alignment does
    // not change the ground truth (spec 3.3: "verify once with data").
    const GlobalClip g = ForwardKinematics(b.stats.skeleton, w.local, 9, 56);
    for (int t = 1; t < g.frame_count; ++t) {
      for (int j = 0; j < 22; ++j) {
        if (g.rotation(t - 1, j).coeffs().dot(g.rotation(t, j).coeffs()) < 0.0) ++flips;
      }
    }
  }
  EXPECT_EQ(flips, 0);
}

TEST_F(LafanPartial, ToeRotationsAreConstant) {
  // Spec 1.6: about 21.45 degrees about local Z in every frame.
  for (const BenchmarkWindow& w : benchmark_->windows) {
    for (int toe : {4, 8}) {
      const Eigen::AngleAxisd aa(w.local.rotation(30, toe));
      ASSERT_NEAR(aa.angle() * 180.0 / 3.14159265358979323846, 21.45, 0.01);
      ASSERT_NEAR(std::abs(aa.axis().z()), 1.0, 1e-6);
    }
  }
}

TEST_F(LafanPartial, InterpolationBeatsZeroVelocityAtEveryLength) {
  const Method zero = ZeroVelocityMethod();
  const Method interp = InterpolationMethod();
  std::printf("LaFAN1-partial, %zu test windows\n%-14s %7s %7s %7s %7s\n",
              benchmark_->windows.size(), "", "5", "15", "30", "45");
  MetricResult z[4], i[4];
  for (int k = 0; k < 4; ++k) {
    z[k] = EvaluateMethod(*benchmark_, zero, kLengths[k]);
    i[k] = EvaluateMethod(*benchmark_, interp, kLengths[k]);
    EXPECT_EQ(z[k].windows, 376);
    EXPECT_LT(i[k].l2p, z[k].l2p) << kLengths[k];
    EXPECT_LT(i[k].l2q, z[k].l2q) << kLengths[k];
    EXPECT_LT(i[k].npss, z[k].npss) << kLengths[k];
    if (k > 0) {
      // Longer gaps are harder for both baselines.
      EXPECT_GT(z[k].l2p, z[k - 1].l2p);
      EXPECT_GT(i[k].l2q, i[k - 1].l2q);
    }
  }
  auto row = [&](const char* name, const MetricResult* r, double MetricResult::*field) {
    std::printf("%-14s %7.4f %7.4f %7.4f %7.4f\n", name, r[0].*field, r[1].*field, r[2].*field,
                r[3].*field);
  };
  row("L2Q zero-vel", z, &MetricResult::l2q);
  row("L2Q interp", i, &MetricResult::l2q);
  row("L2P zero-vel", z, &MetricResult::l2p);
  row("L2P interp", i, &MetricResult::l2p);
  row("NPSS zero-vel", z, &MetricResult::npss);
  row("NPSS interp", i, &MetricResult::npss);
  // Same order of magnitude as the official set's numbers (spec 3.5): a gross convention
  // error (degrees, |FFT|, unsorted signs) would be far off.
  EXPECT_GT(z[0].l2p, 0.5);
  EXPECT_LT(z[0].l2p, 4.0);
  EXPECT_GT(i[3].l2q, 0.5);
  EXPECT_LT(i[3].l2q, 2.5);
}

}  // namespace
}  // namespace silk
