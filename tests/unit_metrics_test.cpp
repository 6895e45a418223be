// LaFAN1 benchmark pieces against the hand-computed vectors of lafan1-benchmark.md section 6.

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "dataio/bvh.h"
#include "dataio/fk.h"
#include "lib/eval/lafan1.h"
#include "lib/eval/metrics.h"
#include "lib/util/error.h"

namespace silk {
namespace {

constexpr double kPi = 3.14159265358979323846;

Quat AxisQuat(int axis, double degrees) {
  return Quat(Eigen::AngleAxisd(degrees * kPi / 180.0, Vec3::Unit(axis)));
}

void ExpectQuat(const Quat& q, double w, double x, double y, double z, double tol = 1e-8) {
  EXPECT_NEAR(q.w(), w, tol);
  EXPECT_NEAR(q.x(), x, tol);
  EXPECT_NEAR(q.y(), y, tol);
  EXPECT_NEAR(q.z(), z, tol);
}

// --- NPSS (6.5) ---------------------------------------------------------------------------

TEST(Npss, OneDimensionUsesTheRealPartOfTheDft) {
  const std::vector<double> gt = {1, 2, 3, 4}, pred = {1, 1, 1, 1};
  // |FFT|^2 would give 1/3; the real part gives 3/14.
  EXPECT_NEAR(Npss(gt, pred, 1, 4, 1), 3.0 / 14.0, 1e-12);
  EXPECT_NEAR(Npss(gt, pred, 1, 4, 1), 0.21428571, 1e-8);
}

TEST(Npss, TwoDimensionsAreWeightedByGroundTruthPower) {
  const std::vector<double> gt = {1, 0, 2, 1, 3, 0, 4, 1};
  const std::vector<double> pred = {1, .5, 1, .5, 1, .5, 1, .5};
  EXPECT_NEAR(Npss(gt, pred, 1, 4, 2), 0.26666667, 1e-8);
  NpssAccumulator accumulator(4);
  accumulator.Add(&gt[0], &pred[0], 2);
  accumulator.Add(&gt[1], &pred[1], 2);
  EXPECT_NEAR(accumulator.total_weight(), 120.0, 1e-9);
  EXPECT_NEAR(accumulator.Value(), (112.0 * 3.0 / 14.0 + 8.0) / 120.0, 1e-12);
}

TEST(Npss, TwoWindowsKeepTheValueBecauseEmdIsScaleInvariant) {
  std::vector<double> gt = {1, 0, 2, 1, 3, 0, 4, 1};
  std::vector<double> pred = {1, .5, 1, .5, 1, .5, 1, .5};
  const std::vector<double> first = gt;
  for (double v : first) gt.push_back(2 * v);
  for (int i = 0; i < 8; ++i) pred.push_back(pred[i]);
  EXPECT_NEAR(Npss(gt, pred, 2, 4, 2), 0.26666667, 1e-8);
}

TEST(Npss, FiveFrameRamp) {
  const std::vector<double> gt = {0.1, 0.2, 0.3, 0.4, 0.5}, pred(5, 0.1);
  EXPECT_NEAR(Npss(gt, pred, 1, 5, 1), 0.25, 1e-12);
  NpssAccumulator accumulator(5);
  accumulator.Add(gt.data(), pred.data());
  EXPECT_NEAR(accumulator.total_weight(), 2.5, 1e-12);
}

TEST(Npss, IdenticalSeriesScoreZeroAndZeroPowerIsGuarded) {
  const std::vector<double> gt = {0.3, -0.1, 0.7, 0.2, 0.0, 0.9};
  EXPECT_NEAR(Npss(gt, gt, 1, 6, 1), 0.0, 1e-15);
  const std::vector<double> zero(6, 0.0);
  const double value = Npss(zero, gt, 1, 6, 1);
  EXPECT_TRUE(std::isfinite(value));
  EXPECT_EQ(value, 0.0);  // a dimension without power has weight 0
  EXPECT_THROW(Npss(gt, gt, 2, 6, 1), Error);
}

// --- L2Q / L2P (6.6) ------------------------------------------------------------------------

std::vector<Quat> SomeRotations(int joints, double phase) {
  std::vector<Quat> q;
  for (int j = 0; j < joints; ++j) {
    q.push_back((AxisQuat(2, 10 * j + phase) * AxisQuat(1, 7 * j - phase) * AxisQuat(0, 3 * j))
                    .normalized());
  }
  return q;
}

TEST(L2Q, NegatedQuaternionsAreSqrt88ApartUntilAligned) {
  const std::vector<Quat> gt = SomeRotations(22, 5.0);
  std::vector<Quat> pred = gt;
  for (Quat& q : pred) q.coeffs() = -q.coeffs();
  EXPECT_NEAR(QuaternionError(pred, gt), std::sqrt(88.0), 1e-12);
  EXPECT_NEAR(QuaternionError(pred, gt), 9.38083152, 1e-8);
  EXPECT_NEAR(QuaternionError(gt, gt), 0.0, 1e-15);
  AlignSigns(gt, 22, &pred);
  EXPECT_NEAR(QuaternionError(pred, gt), 0.0, 1e-15);
}

TEST(L2Q, AlignmentChainsForwardInTime) {
  // Anchor q, then frames -q1, q2 (close to q): frame 0 flips to q1, frame 1 stays.
  const Quat anchor = AxisQuat(1, 10);
  const Quat q1 = AxisQuat(1, 20), q2 = AxisQuat(1, 30);
  std::vector<Quat> run = {Quat(-q1.w(), -q1.x(), -q1.y(), -q1.z()), q2};
  AlignSigns({anchor}, 1, &run);
  ExpectQuat(run[0], q1.w(), q1.x(), q1.y(), q1.z(), 1e-15);
  ExpectQuat(run[1], q2.w(), q2.x(), q2.y(), q2.z(), 1e-15);
  // Only the previous frame decides: a sequence drifting past 90 degrees keeps continuity.
  std::vector<Quat> drift;
  for (int t = 1; t <= 20; ++t) drift.push_back(AxisQuat(0, 20.0 * t));
  for (size_t t = 0; t < drift.size(); t += 3) drift[t].coeffs() = -drift[t].coeffs();
  AlignSigns({Quat::Identity()}, 1, &drift);
  Quat previous = Quat::Identity();
  for (const Quat& q : drift) {
    EXPECT_GE(previous.coeffs().dot(q.coeffs()), 0.0);
    previous = q;
  }
  EXPECT_LT(drift.back().w(), 0.0);  // 400 degrees: the continuous branch has w < 0
}

TEST(L2P, OneStdOnOneCoordinateIsOne) {
  std::vector<double> std_dev;
  for (int c = 0; c < 66; ++c) std_dev.push_back(10.0 + c);
  std::vector<Vec3> gt;
  for (int j = 0; j < 22; ++j) gt.push_back(Vec3(j, 2.0 * j, -1.0 * j));
  for (int c : {0, 31, 65}) {
    std::vector<Vec3> pred = gt;
    pred[c / 3][c % 3] += std_dev[c];
    EXPECT_NEAR(PositionError(pred, gt, std_dev), 1.0, 1e-12);
    std::vector<Vec3> pred_moved = pred, gt_moved = gt;
    for (Vec3& p : pred_moved) p += Vec3(100, -3, 42);
    for (Vec3& p : gt_moved) p += Vec3(100, -3, 42);
    EXPECT_NEAR(PositionError(pred_moved, gt_moved, std_dev), 1.0, 1e-12);
  }
  std::vector<Vec3> pred = gt;
  pred[0] += Vec3(std_dev[0] * 3, std_dev[1] * 4, 0);
  EXPECT_NEAR(PositionError(pred, gt, std_dev), 5.0, 1e-12);
}

// --- Windows (6.7) ---------------------------------------------------------------------------

TEST(Windows, CountsFollowTheStrictRmibRule) {
  struct Row {
    int frames, test, stats, train;
  };
  for (const Row& row : {Row{7840, 195, 390, 1560}, Row{1000, 24, 48, 192}, Row{145, 2, 5, 21},
                         Row{105, 1, 3, 13}, Row{66, 1, 1, 5}, Row{65, 0, 1, 5}}) {
    EXPECT_EQ(WindowCount(row.frames, 65, 40), row.test) << row.frames;
    EXPECT_EQ(WindowCount(row.frames, 50, 20), row.stats) << row.frames;
    EXPECT_EQ(WindowCount(row.frames, 41, 5), row.train) << row.frames;
  }
  EXPECT_EQ(WindowCount(10, 65, 40), 0);
  const std::vector<int> starts = WindowStarts(145, 65, 40);
  ASSERT_EQ(starts.size(), 2u);
  EXPECT_EQ(starts[1], 40);  // 80 + 65 = 145 is not < 145
  // LaFAN1-partial test takes: 5047, 4742, 5391 frames -> 125 + 117 + 134 = 376.
  EXPECT_EQ(WindowCount(5047, 65, 40) + WindowCount(4742, 65, 40) + WindowCount(5391, 65, 40), 376);
}

TEST(Selection, SubjectTokens) {
  EXPECT_EQ(SubjectOfFileName("walk1_subject5.bvh"), 5);
  EXPECT_EQ(SubjectOfFileName("/a/b/fallAndGetUp1_subject12.bvh"), 12);
  EXPECT_EQ(SubjectOfFileName("aiming1_subject1_walk.bvh"), 1);
  EXPECT_EQ(SubjectOfFileName("dance2_subject5_bobbing.bvh"), 5);
  EXPECT_EQ(SubjectOfFileName("walk1_subjects5.bvh"), -1);
  EXPECT_EQ(SubjectOfFileName("walk1_xsubject5.bvh"), -1);
  EXPECT_EQ(SubjectOfFileName("dataset-1_bow_active_001.bvh"), -1);
  EXPECT_EQ(ParseSubjectList("1-4"), (std::vector<int>{1, 2, 3, 4}));
  EXPECT_EQ(ParseSubjectList("5"), (std::vector<int>{5}));
  EXPECT_EQ(ParseSubjectList("3,1-2,3"), (std::vector<int>{1, 2, 3}));
  EXPECT_EQ(FormatSubjectList({1, 2, 3, 4, 7}), "1-4,7");
  EXPECT_THROW(ParseSubjectList(""), Error);
  EXPECT_THROW(ParseSubjectList("4-1"), Error);
  EXPECT_THROW(ParseSubjectList("a"), Error);
  EXPECT_THROW(ParseSubjectList("1,"), Error);
  // At most kMaxSubjects (fuzz_options: "2-8208208" took 0.8 s; "1-2000000000" would need GBs).
  EXPECT_EQ(ParseSubjectList("1-10000").size(), 10000u);
  EXPECT_THROW(ParseSubjectList("2-8208208"), Error);
  EXPECT_THROW(ParseSubjectList("1-2000000000"), Error);
  EXPECT_THROW(ParseSubjectList("1-6000,20001-26000"), Error);
}

TEST(Selection, ForwardAxis) {
  const ForwardAxis f = ParseForwardAxis("-Z");
  EXPECT_EQ(f.axis, 2);
  EXPECT_EQ(f.sign, -1);
  EXPECT_EQ(ParseForwardAxis("y").axis, 1);
  EXPECT_EQ(FormatForwardAxis(ParseForwardAxis("X")), "+X");
  EXPECT_THROW(ParseForwardAxis("W"), Error);
  EXPECT_THROW(ParseForwardAxis("+"), Error);
}

// --- Facing (6.3) -------------------------------------------------------------------------------

TEST(Facing, RootRotatedAboutXFacesPlusXAfterCanonicalisation) {
  const Quat root = AxisQuat(0, 90);  // forward (local +Y) -> world +Z
  const Quat yaw = FacingYaw(root, ForwardAxis{});
  ExpectQuat(yaw, 0.70710678, 0, -0.70710678, 0);
  const Quat turned = yaw.conjugate() * root;
  ExpectQuat(turned, 0.5, 0.5, 0.5, -0.5);
  const Vec3 forward = turned * Vec3::UnitY();
  EXPECT_NEAR(forward.x(), 1.0, 1e-8);
  EXPECT_NEAR(forward.y(), 0.0, 1e-12);
  EXPECT_NEAR(forward.z(), 0.0, 1e-8);
}

TEST(Facing, CanonicalWindowIsCentredAndFacesPlusXAtFrame9) {
  LocalClip window;
  window.Resize(12, 2);
  for (int f = 0; f < 12; ++f) {
    window.rotation(f, 0) = AxisQuat(1, 30 + f) * AxisQuat(0, 90);
    window.rotation(f, 1) = AxisQuat(2, f);
    window.root_positions[f] = Vec3(100 + 3 * f, 90 + f, -50 + 2 * f);
  }
  const Vec3 forward9 = window.rotation(9, 0) * Vec3::UnitY();
  EXPECT_NEAR(forward9.x(), std::sin((30 + 9) * kPi / 180), 1e-12);
  const LocalClip before = window;
  CanonicaliseWindow(&window, ForwardAxis{}, 9);
  const Vec3 f = window.rotation(9, 0) * Vec3::UnitY();
  EXPECT_NEAR(f.x(), 1.0, 1e-7);
  EXPECT_NEAR(f.z(), 0.0, 1e-12);
  double mean_x = 0, mean_z = 0;
  for (int t = 0; t < 12; ++t) {
    mean_x += window.root_positions[t].x();
    mean_z += window.root_positions[t].z();
    EXPECT_NEAR(window.root_positions[t].y(), before.root_positions[t].y(), 1e-12);
    // Only the root changes; the non-root joint is untouched.
    EXPECT_EQ(window.rotation(t, 1).coeffs(), before.rotation(t, 1).coeffs());
  }
  EXPECT_NEAR(mean_x, 0.0, 1e-10);
  EXPECT_NEAR(mean_z, 0.0, 1e-10);
  // The distance between two frames' roots is unchanged by the rigid turn.
  EXPECT_NEAR((window.root_positions[11] - window.root_positions[0]).norm(),
              (before.root_positions[11] - before.root_positions[0]).norm(), 1e-10);
}

TEST(Facing, OtherForwardAxesAndDegenerateCase) {
  // A skeleton whose root's local -Z is forward: root = yaw of 60 degrees.
  const Quat root = AxisQuat(1, 60);
  const ForwardAxis minus_z{2, -1};
  const Vec3 f = (FacingYaw(root, minus_z).conjugate() * root) * Vec3(0, 0, -1);
  EXPECT_NEAR(f.x(), 1.0, 1e-7);
  EXPECT_NEAR(f.z(), 0.0, 1e-12);
  // Forward pointing straight up: yaw is left alone.
  ExpectQuat(FacingYaw(Quat::Identity(), ForwardAxis{}), 1, 0, 0, 0, 0);
  // Facing -X: a half turn.
  const Quat back = AxisQuat(2, 90);  // local +Y -> world -X
  const Vec3 b = (FacingYaw(back, ForwardAxis{}).conjugate() * back) * Vec3::UnitY();
  EXPECT_NEAR(b.x(), 1.0, 1e-7);
}

// --- Clip loading and continuity (1.4) --------------------------------------------------------

Motion TwoJointMotion(const std::vector<std::vector<double>>& frames) {
  Motion motion;
  Joint root;
  root.name = "Hips";
  root.channels = {{false, 0}, {false, 1}, {false, 2}, {true, 2}, {true, 1}, {true, 0}};
  Joint child;
  child.name = "Spine";
  child.parent = 0;
  child.offset = Vec3(6.9, -2.6, 0.0);
  child.channels = {{true, 2}, {true, 1}, {true, 0}};
  motion.skeleton.joints = {root, child};
  motion.frame_count = static_cast<int>(frames.size());
  for (const auto& f : frames) motion.values.insert(motion.values.end(), f.begin(), f.end());
  return motion;
}

TEST(Clip, EulerConventionOffsetsAndFileLevelSignContinuity) {
  const Motion motion = TwoJointMotion(
      {{1, 2, 3, 30, 45, 60, -120.5, 10.25, 170}, {4, 5, 6, 30, 45, 60, -120.5, 10.25, -170}});
  const BenchmarkClip clip = BenchmarkClipOfMotion(motion, "toy.bvh");
  ASSERT_EQ(clip.local.frame_count, 2);
  ExpectQuat(clip.local.rotation(0, 0), 0.82236317, 0.36042341, 0.43967974, 0.02226003);
  ExpectQuat(clip.local.rotation(0, 1), -0.0341849, 0.4991114, -0.85757406, -0.1195238, 1e-7);
  // X = 170 -> -170 is a 20-degree step whose raw product quaternion flips sign: the pass
  // keeps frame 1 on frame 0's hemisphere.
  const Quat raw1 = AxisQuat(2, -120.5) * AxisQuat(1, 10.25) * AxisQuat(0, -170);
  EXPECT_LT(raw1.coeffs().dot(clip.local.rotation(0, 1).coeffs()), 0.0);
  EXPECT_GT(clip.local.rotation(0, 1).coeffs().dot(clip.local.rotation(1, 1).coeffs()), 0.9);
  EXPECT_NEAR(std::abs(raw1.coeffs().dot(clip.local.rotation(1, 1).coeffs())), 1.0, 1e-12);
  EXPECT_EQ(clip.local.root_positions[1], Vec3(4, 5, 6));
  EXPECT_EQ(clip.fk_skeleton.offsets[1], Vec3(6.9, -2.6, 0.0));
  EXPECT_EQ(clip.fk_skeleton.parents, (std::vector<int>{-1, 0}));
  // FK: the child sits at root + R_root * offset.
  const GlobalClip global = ForwardKinematics(clip.fk_skeleton, clip.local, 0, 2);
  const Vec3 expected = Vec3(1, 2, 3) + clip.local.rotation(0, 0) * Vec3(6.9, -2.6, 0.0);
  EXPECT_NEAR((global.position(0, 1) - expected).norm(), 0.0, 1e-12);
  EXPECT_THROW(ForwardKinematics(clip.fk_skeleton, clip.local, 1, 2), Error);
}

TEST(Clip, QuaternionFkMatchesMatrixFkOnTheLafanFixture) {
  const Motion motion = ReadBvhFile(std::string(SILK_SOURCE_DIR) + "/tests/data/example.bvh");
  const BenchmarkClip clip = BenchmarkClipOfMotion(motion, "example.bvh");
  ASSERT_EQ(clip.local.frame_count, motion.frame_count);
  const GlobalClip global = ForwardKinematics(clip.fk_skeleton, clip.local, 0, motion.frame_count);
  for (int f = 0; f < motion.frame_count; f += 7) {
    const GlobalPose reference = GlobalPoseOf(motion, f);
    for (int j = 0; j < clip.local.joint_count; ++j) {
      ASSERT_NEAR((global.position(f, j) - reference.position[j]).norm(), 0.0, 1e-9) << f;
      ASSERT_NEAR((QuatToMatrix(global.rotation(f, j)) - reference.rotation[j]).norm(), 0.0, 1e-12);
      if (f > 0) {
        ASSERT_GE(clip.local.rotation(f - 1, j).coeffs().dot(clip.local.rotation(f, j).coeffs()),
                  0.0);
      }
    }
  }
}

// --- Baselines (3.1, 6.4) ---------------------------------------------------------------------

TEST(Baselines, InterpolationWeights) {
  const std::vector<double> w = InterpolationWeights(5);
  ASSERT_EQ(w.size(), 5u);
  for (int k = 0; k < 5; ++k) EXPECT_NEAR(w[k], (k + 1) / 6.0, 1e-15);
}

// A benchmark of one 16-frame, two-joint window (context 10, so n <= 5).
Benchmark ToyBenchmark() {
  Benchmark benchmark;
  benchmark.context = 10;
  benchmark.stats.skeleton.parents = {-1, 0};
  benchmark.stats.skeleton.offsets = {Vec3::Zero(), Vec3(0, 10, 0)};
  benchmark.stats.position_std = {2, 3, 4, 5, 6, 7};
  benchmark.stats.position_mean = {0, 0, 0, 0, 0, 0};
  BenchmarkWindow window;
  window.file = "toy_subject5.bvh";
  window.local.Resize(16, 2);
  for (int f = 0; f < 16; ++f) {
    window.local.rotation(f, 0) = AxisQuat(1, 12.0 * f);
    window.local.rotation(f, 1) = AxisQuat(0, 5.0 * f) * AxisQuat(2, f);
    window.local.root_positions[f] = Vec3(2.0 * f, 80, -f);
  }
  benchmark.windows.push_back(window);
  return benchmark;
}

TEST(Baselines, InterpolationSlerpsBetweenFrame9AndTheTarget) {
  const Benchmark benchmark = ToyBenchmark();
  const BenchmarkWindow& window = benchmark.windows[0];
  LocalClip prediction;
  prediction.Resize(5, 2);
  InterpolationMethod().predict(window, 5, &prediction);
  for (int k = 0; k < 5; ++k) {
    const double w = (k + 1) / 6.0;
    // The root turns 12 degrees a frame about Y, so halfway frames are exact.
    const Quat expected = AxisQuat(1, 12.0 * (9 + 6 * w));
    ExpectQuat(prediction.rotation(k, 0), expected.w(), expected.x(), expected.y(), expected.z(),
               1e-12);
    EXPECT_NEAR((prediction.root_positions[k] - Vec3(2.0 * (9 + 6 * w), 80, -(9 + 6 * w))).norm(),
                0.0, 1e-12);
  }
  // The root is linear in time, so interpolation scores zero L2P on the root; the child too
  // except for SLERP's composition: all metrics small, zero-velocity much worse.
  const MetricResult interp = EvaluateMethod(benchmark, InterpolationMethod(), 5);
  const MetricResult zero = EvaluateMethod(benchmark, ZeroVelocityMethod(), 5);
  EXPECT_EQ(interp.windows, 1);
  EXPECT_LT(interp.l2p, 0.05);
  EXPECT_LT(interp.l2q, 0.01);
  EXPECT_GT(zero.l2p, 10 * interp.l2p);
  EXPECT_GT(zero.l2q, 10 * interp.l2q);
}

TEST(Baselines, ZeroVelocityByHand) {
  const Benchmark benchmark = ToyBenchmark();
  const MetricResult zero = EvaluateMethod(benchmark, ZeroVelocityMethod(), 1);
  // One transition frame (10), prediction = frame 9. The root moves (2, 0, -1); the child
  // (10 cm up the root's local Y, which the root's Y rotation keeps vertical) moves the same.
  const double l2p = std::sqrt((2.0 / 2) * (2.0 / 2) + (1.0 / 4) * (1.0 / 4) +
                               (2.0 / 5) * (2.0 / 5) + (1.0 / 7) * (1.0 / 7));
  EXPECT_NEAR(zero.l2p, l2p, 1e-12);
  const LocalClip& gt = benchmark.windows[0].local;
  const Quat g9_root = gt.rotation(9, 0), g10_root = gt.rotation(10, 0);
  const Quat g9_child = g9_root * gt.rotation(9, 1), g10_child = g10_root * gt.rotation(10, 1);
  const double l2q = std::sqrt((g9_root.coeffs() - g10_root.coeffs()).squaredNorm() +
                               (g9_child.coeffs() - g10_child.coeffs()).squaredNorm());
  EXPECT_NEAR(zero.l2q, l2q, 1e-12);
  // A single frame's spectrum is all in bin 0: NPSS is 0.
  EXPECT_NEAR(zero.npss, 0.0, 1e-15);
}

TEST(Evaluate, PerfectAndSignFlippedPredictionsScoreZero) {
  const Benchmark benchmark = ToyBenchmark();
  Method oracle;
  oracle.name = "oracle";
  oracle.predict = [](const BenchmarkWindow& window, int n, LocalClip* prediction) {
    for (int k = 0; k < n; ++k) {
      for (int j = 0; j < 2; ++j) prediction->rotation(k, j) = window.local.rotation(10 + k, j);
      prediction->root_positions[k] = window.local.root_positions[10 + k];
    }
  };
  Method flipped = oracle;
  flipped.name = "flipped";
  flipped.predict = [&oracle](const BenchmarkWindow& window, int n, LocalClip* prediction) {
    oracle.predict(window, n, prediction);
    for (int k = 0; k < n; k += 2) {
      prediction->rotation(k, 1).coeffs() *= -1.0;
      prediction->rotation(k, 0).coeffs() *= -2.0;  // also unnormalised
    }
  };
  for (const Method& method : {oracle, flipped}) {
    const MetricResult r = EvaluateMethod(benchmark, method, 5);
    EXPECT_NEAR(r.l2p, 0.0, 1e-12) << method.name;
    EXPECT_NEAR(r.l2q, 0.0, 1e-12) << method.name;
    EXPECT_NEAR(r.npss, 0.0, 1e-12) << method.name;
  }
  // The batch interface gives the same numbers as the per-window one.
  Method batched;
  batched.name = "interpolation-batched";
  batched.predict_batch = [](const std::vector<const BenchmarkWindow*>& windows, int n,
                             std::vector<LocalClip>* predictions) {
    const Method interp = InterpolationMethod();
    for (size_t i = 0; i < windows.size(); ++i) interp.predict(*windows[i], n, &(*predictions)[i]);
  };
  const MetricResult a = EvaluateMethod(benchmark, batched, 4);
  const MetricResult b = EvaluateMethod(benchmark, InterpolationMethod(), 4);
  EXPECT_EQ(a.l2p, b.l2p);
  EXPECT_EQ(a.npss, b.npss);
  // Too long for the 16-frame window (needs 10 + 6 + 1 frames).
  EXPECT_THROW(EvaluateMethod(benchmark, InterpolationMethod(), 6), Error);
  Method wrong_size = oracle;
  wrong_size.predict = [](const BenchmarkWindow&, int, LocalClip* prediction) {
    prediction->Resize(1, 2);
  };
  EXPECT_THROW(EvaluateMethod(benchmark, wrong_size, 3), Error);
}

// The statistics are of one joint tree: a clip of another one is refused, naming both files.
TEST(Stats, AClipOfAnotherSkeletonIsRefused) {
  std::vector<std::vector<double>> frames(30, std::vector<double>(9, 0.0));
  const BenchmarkClip first = BenchmarkClipOfMotion(TwoJointMotion(frames), "a_subject1.bvh");
  Motion renamed = TwoJointMotion(frames);
  renamed.skeleton.joints[1].name = "Spine1";
  const BenchmarkClip other = BenchmarkClipOfMotion(renamed, "b_subject1.bvh");
  try {
    ComputeBenchmarkStats({&first, &other}, 12, 5, ForwardAxis{}, 9);
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "b_subject1.bvh: another skeleton than a_subject1.bvh: joint 1 is "
                           "'Spine1' instead of 'Spine'");
  }
}

TEST(Stats, ToyStatisticsAreCentredPerWindow) {
  std::vector<std::vector<double>> frames;
  for (int f = 0; f < 30; ++f) {
    frames.push_back({500.0 + 0.5 * f, 90.0 + std::sin(f * 0.3), 17.0 + 4 * f, 30.0 + f, 0, 90,
                      static_cast<double>(f), 0, 0});
  }
  const BenchmarkClip clip = BenchmarkClipOfMotion(TwoJointMotion(frames), "toy_subject1.bvh");
  const BenchmarkStats stats = ComputeBenchmarkStats({&clip}, 12, 5, ForwardAxis{}, 9);
  EXPECT_EQ(stats.window_count, WindowCount(30, 12, 5));
  EXPECT_EQ(stats.window_count, 4);
  EXPECT_EQ(stats.frame_count, 48);
  ASSERT_EQ(stats.position_mean.size(), 6u);
  EXPECT_NEAR(stats.position_mean[0], 0.0, 1e-9);
  EXPECT_NEAR(stats.position_mean[2], 0.0, 1e-9);
  // Root Y is untouched by canonicalisation: its mean/std are those of the frames used.
  double sum = 0, sum_sq = 0;
  for (int s : WindowStarts(30, 12, 5)) {
    for (int f = s; f < s + 12; ++f) {
      const double y = 90.0 + std::sin(f * 0.3);
      sum += y;
      sum_sq += y * y;
    }
  }
  EXPECT_NEAR(stats.position_mean[1], sum / 48, 1e-12);
  EXPECT_NEAR(stats.position_std[1], std::sqrt(sum_sq / 48 - (sum / 48) * (sum / 48)), 1e-9);
  // Straight-line root motion: after facing, X carries the motion, so std X > std Z.
  EXPECT_GT(stats.position_std[0], stats.position_std[2]);
}

}  // namespace
}  // namespace silk
