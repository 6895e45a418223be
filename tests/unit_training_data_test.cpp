#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <set>

#include "dataio/features.h"
#include "dataio/rotation.h"
#include "lib/train/corpus.h"
#include "lib/util/error.h"
#include "lib/windows/gaps.h"
#include "tests/test_util.h"

namespace silk {
namespace {

namespace fs = std::filesystem;

constexpr double kPi = 3.14159265358979323846;

using test::ErrorOf;

fs::path FreshDir(const std::string& name) { return test::FreshTestDir("training_data_" + name); }

// A 4-joint skeleton: Hips (6 channels), LeftUpLeg (bends), RightUpLeg (never rotates),
// LeftLeg. The root moves x(f) = 0.5 f^2 cm along its facing direction, facing yaw_degrees(f).
Motion HandMadeMotion(int frames, double yaw_start = 30.0, double yaw_step = 0.0) {
  Motion motion;
  auto add = [&](const std::string& name, int parent, Eigen::Vector3d offset, bool root) {
    Joint joint;
    joint.name = name;
    joint.parent = parent;
    joint.offset = offset;
    if (root) {
      for (int axis = 0; axis < 3; ++axis) joint.channels.push_back({false, axis});
    }
    joint.channels.push_back({true, 2});
    joint.channels.push_back({true, 1});
    joint.channels.push_back({true, 0});
    motion.skeleton.joints.push_back(joint);
  };
  add("Hips", -1, {0, 0, 0}, true);
  add("LeftUpLeg", 0, {0, -5, 10}, false);
  add("LeftLeg", 1, {0, -40, 0}, false);
  add("RightUpLeg", 0, {0, -5, -10}, false);
  motion.frame_time = 1.0 / 30.0;
  motion.frame_count = frames;
  motion.values.assign(static_cast<size_t>(frames) * motion.skeleton.channel_count(), 0.0);
  double s_previous = 0;
  double x = 0, z = 0;
  for (int f = 0; f < frames; ++f) {
    double yaw = (yaw_start + yaw_step * f) * kPi / 180.0;
    double s = 0.5 * f * f;
    x += (s - s_previous) * std::cos(yaw);
    z += -(s - s_previous) * std::sin(yaw);
    s_previous = s;
    double* v = motion.frame(f);
    v[0] = x;
    v[1] = 90;
    v[2] = z;
    v[3] = 0;                       // Hips Z
    v[4] = yaw * 180.0 / kPi;       // Hips Y
    v[5] = 0;                       // Hips X
    v[6] = 20 * std::sin(0.3 * f);  // LeftUpLeg Z
    v[9] = 10 * std::cos(0.2 * f);  // LeftLeg Z
  }
  return motion;
}

FeatureRig HandMadeRig() {
  FeatureRig rig;
  rig.pelvis = 0;
  rig.forward.axis = 0;  // +X of the pelvis is forward
  rig.forward.sign = 1;
  return rig;
}

TrainingCorpus CorpusOf(const std::vector<Motion>& motions) {
  TrainingCorpus corpus;
  corpus.skeleton = motions.at(0).skeleton;
  corpus.rig = HandMadeRig();
  for (size_t i = 0; i < motions.size(); ++i) {
    Take take;
    take.name = "take" + std::to_string(i) + "_subject" + std::to_string(i + 1);
    take.path = take.name + ".bvh";
    take.subject = static_cast<int>(i + 1);
    take.fps = motions[i].fps();
    take.rig = corpus.rig;
    take.poses = PosesOf(motions[i], corpus.rig);
    corpus.takes.push_back(take);
  }
  return corpus;
}

TEST(TrainingData, SelectsFilesBySubject) {
  fs::path dir = FreshDir("select");
  for (const char* name : {"walk1_subject1.bvh", "walk1_subject5.bvh", "aiming1_subject2_walk.bvh",
                           "dance_subject4.BVH", "bow_001.bvh", "notes.txt"}) {
    std::ofstream(dir / name) << "x";
  }
  auto names = [](const std::vector<std::string>& files) {
    std::vector<std::string> out;
    for (const auto& f : files) out.push_back(fs::path(f).filename().string());
    return out;
  };
  EXPECT_EQ(names(SelectBvhFiles({dir.string()}, ParseSubjectList("1-4"))),
            (std::vector<std::string>{"aiming1_subject2_walk.bvh", "dance_subject4.BVH",
                                      "walk1_subject1.bvh"}));
  EXPECT_EQ(names(SelectBvhFiles({dir.string()}, {5})),
            (std::vector<std::string>{"walk1_subject5.bvh"}));
  // Without a filter every BVH, including those without a subject token.
  EXPECT_EQ(
      names(SelectBvhFiles({dir.string(), (dir / "bow_001.bvh").string()}, {})),
      (std::vector<std::string>{"aiming1_subject2_walk.bvh", "bow_001.bvh", "dance_subject4.BVH",
                                "walk1_subject1.bvh", "walk1_subject5.bvh"}));
  EXPECT_NE(ErrorOf([&] {
              SelectBvhFiles({dir.string()}, {7, 8});
            }).find("no BVH files of subjects 7-8 in " + dir.string()),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] {
              SelectBvhFiles({(dir / "nope").string()}, {});
            }).find("no such file or folder"),
            std::string::npos);
}

TEST(TrainingData, WindowCountsOnHandMadeClips) {
  EXPECT_EQ(TrainingWindowCount(41, 5), 0);
  EXPECT_EQ(TrainingWindowCount(42, 5), 1);  // start + 42 <= n: a clip of exactly 42 frames has one
  EXPECT_EQ(TrainingWindowCount(46, 5), 1);
  EXPECT_EQ(TrainingWindowCount(47, 5), 2);
  EXPECT_EQ(TrainingWindowCount(100, 5), 12);
  EXPECT_EQ(TrainingWindowCount(100, 20), 3);
  TrainingCorpus corpus = CorpusOf({HandMadeMotion(47), HandMadeMotion(41), HandMadeMotion(100)});
  std::vector<WindowRef> windows = MakeWindows(corpus, {0, 1, 2}, 5);
  ASSERT_EQ(windows.size(), 2u + 0u + 12u);
  EXPECT_EQ(windows[0], (WindowRef{0, 0}));
  EXPECT_EQ(windows[1], (WindowRef{0, 5}));
  EXPECT_EQ(windows[2], (WindowRef{2, 0}));
  EXPECT_EQ(windows.back(), (WindowRef{2, 55}));  // 55 + 42 = 97 <= 100; 60 + 42 > 100
  EXPECT_EQ(MakeWindows(corpus, {2}, 20).size(), 3u);
}

TEST(TrainingData, CanonicalisesAtTheLastContextFrame) {
  TrainingCorpus corpus = CorpusOf({HandMadeMotion(80, 30.0, 2.0)});
  DataOptions options;
  const int pose_size = PoseSize(4);
  for (int start : {0, 13}) {
    WindowFeatures features = WindowFeaturesOf(corpus, {0, start}, options);
    ASSERT_EQ(features.frames, 41);
    ASSERT_EQ(features.d_out, pose_size);
    ASSERT_EQ(features.d_in, InputSize(4));
    const double* anchor = features.outputs.data() + kAnchorFrame * pose_size;
    EXPECT_NEAR(anchor[0], 0.0, 1e-9);
    EXPECT_NEAR(anchor[1], 0.0, 1e-9);
    EXPECT_NEAR(anchor[2], 1.0, 1e-12);
    EXPECT_NEAR(anchor[3], 0.0, 1e-12);
    // The yaw of frame t relative to the anchor is 2 degrees per frame.
    const double* later = features.outputs.data() + 20 * pose_size;
    EXPECT_NEAR(std::atan2(later[3], later[2]) * 180 / kPi, 2.0 * (20 - kAnchorFrame), 1e-9);
    // Joint features are root-relative already: unchanged.
    const double* original = corpus.takes[0].poses.row(start + 20).data();
    for (int i = 4; i < pose_size; ++i) EXPECT_DOUBLE_EQ(later[i], original[i]);
    // Rigid: distances between trajectory points are preserved.
    const double* first = features.outputs.data();
    double moved = std::hypot(later[0] - first[0], later[1] - first[1]);
    const double* raw_first = corpus.takes[0].poses.row(start).data();
    EXPECT_NEAR(moved, std::hypot(original[0] - raw_first[0], original[1] - raw_first[1]), 1e-9);
  }
}

TEST(TrainingData, VelocityRuleAtWindowEdges) {
  // Constant facing, the root moves 0.5 f^2 cm forward: between frames a and a+1 it moves
  // a + 0.5 cm, so its root-frame velocity is ((a + 0.5) * 30, 0) cm/s.
  TrainingCorpus corpus = CorpusOf({HandMadeMotion(80)});
  DataOptions options;
  const int pose_size = PoseSize(4);
  const int d_in = InputSize(4);
  auto root_velocity = [&](const WindowFeatures& features, int t) {
    const double* v = features.inputs.data() + static_cast<size_t>(t) * d_in + pose_size;
    return std::array<double, 4>{v[0], v[1], v[2], v[3]};
  };
  // Window at the start of the take: frame 0 uses (0, 1).
  WindowFeatures at_start = WindowFeaturesOf(corpus, {0, 0}, options);
  EXPECT_NEAR(root_velocity(at_start, 0)[0], 0.5 * 30, 1e-7);
  EXPECT_NEAR(root_velocity(at_start, 0)[1], 0.0, 1e-7);
  EXPECT_NEAR(root_velocity(at_start, 0)[2], 1.0, 1e-12);      // cos of no turn
  EXPECT_NEAR(root_velocity(at_start, 1)[0], 0.5 * 30, 1e-7);  // (0, 1) as well
  EXPECT_NEAR(root_velocity(at_start, 5)[0], 4.5 * 30, 1e-7);  // (4, 5)
  // Window inside the take: frame 0 uses the frame before the window (start-1, start).
  WindowFeatures inside = WindowFeaturesOf(corpus, {0, 7}, options);
  EXPECT_NEAR(root_velocity(inside, 0)[0], 6.5 * 30, 1e-7);   // (6, 7)
  EXPECT_NEAR(root_velocity(inside, 9)[0], 15.5 * 30, 1e-7);  // (15, 16): anchor, backward
  // From frame 10 on (a possible target keyframe B): (B, B+1).
  EXPECT_NEAR(root_velocity(inside, 10)[0], 17.5 * 30, 1e-7);  // (17, 18)
  EXPECT_NEAR(root_velocity(inside, 40)[0], 47.5 * 30, 1e-7);  // (47, 48): window's last frame
  // The full velocity block equals VelocityOf on the take's own poses (velocities do not
  // change under canonicalisation).
  std::vector<double> expected(pose_size);
  const PoseMatrix& poses = corpus.takes[0].poses;
  VelocityOf(poses.row(7 + 25).data(), poses.row(7 + 26).data(), 4, 30.0, expected.data());
  for (int i = 0; i < pose_size; ++i) {
    EXPECT_NEAR(inside.inputs[25 * d_in + pose_size + i], expected[i], 1e-9) << i;
  }
  // --velocity none: the input is the pose only.
  options.velocity = VelocityMode::kNone;
  WindowFeatures pose_only = WindowFeaturesOf(corpus, {0, 7}, options);
  EXPECT_EQ(pose_only.d_in, pose_size);
  EXPECT_EQ(pose_only.inputs, pose_only.outputs);
}

TEST(TrainingData, NormalisationStatisticsAndClamp) {
  TrainingCorpus corpus = CorpusOf({HandMadeMotion(90, 10.0, 1.5), HandMadeMotion(60, -40.0)});
  DataOptions options;
  std::vector<WindowRef> windows = MakeWindows(corpus, {0, 1}, 5);
  Normalisation norm = ComputeNormalisation(corpus, windows, options);
  const int d_in = InputSize(4);
  const int d_out = PoseSize(4);
  ASSERT_EQ(norm.input_mean.size(), static_cast<size_t>(d_in));
  ASSERT_EQ(norm.output_std.size(), static_cast<size_t>(d_out));
  // Brute force, two-pass, population std.
  std::vector<double> sum(d_in, 0.0), sum_sq(d_in, 0.0);
  double count = 0;
  std::vector<WindowFeatures> all;
  for (const WindowRef& w : windows) all.push_back(WindowFeaturesOf(corpus, w, options));
  for (const auto& f : all) {
    for (int t = 0; t < f.frames; ++t, ++count) {
      for (int i = 0; i < d_in; ++i) sum[i] += f.inputs[t * d_in + i];
    }
  }
  for (const auto& f : all) {
    for (int t = 0; t < f.frames; ++t) {
      for (int i = 0; i < d_in; ++i) {
        double d = f.inputs[t * d_in + i] - sum[i] / count;
        sum_sq[i] += d * d;
      }
    }
  }
  int clamped = 0;
  for (int i = 0; i < d_in; ++i) {
    double mean = sum[i] / count;
    double std_dev = std::sqrt(sum_sq[i] / count);
    EXPECT_NEAR(norm.input_mean[i], mean, 1e-9 * (1 + std::abs(mean))) << i;
    if (std_dev < kMinStd) {
      EXPECT_EQ(norm.input_std[i], 1.0) << i;
      ++clamped;
    } else {
      EXPECT_NEAR(norm.input_std[i], std_dev, 1e-7 * (1 + std_dev)) << i;
    }
  }
  // RightUpLeg (joint 3) never rotates: its root-space 6D is constant (1,0,0, 0,1,0),
  // so its 6 rotation features and its angular velocity have std 0 -> 1.
  const int rotation = PoseRotationOffset(4) + 6 * 3;
  for (int k = 0; k < 6; ++k) {
    EXPECT_EQ(norm.output_std[rotation + k], 1.0);
    EXPECT_NEAR(norm.output_mean[rotation + k], (k == 0 || k == 4) ? 1.0 : 0.0, 1e-12);
  }
  EXPECT_GE(clamped, 12);
  // The root speed does vary: not clamped.
  EXPECT_GT(norm.input_std[PoseSize(4)], 1.0);
}

TEST(TrainingData, BatchZeroFillsMissingFramesInNormalisedSpace) {
  TrainingCorpus corpus = CorpusOf({HandMadeMotion(120, 0.0, 1.0)});
  DataOptions options;
  std::vector<WindowRef> windows = MakeWindows(corpus, {0}, 5);
  Normalisation norm = ComputeNormalisation(corpus, windows, options);
  std::vector<WindowRef> chosen = {windows[3], windows[0], windows[7]};
  const int missing = 7;
  Batch batch = MakeBatch(corpus, chosen, missing, norm, options);
  ASSERT_EQ(batch.batch, 3);
  ASSERT_EQ(batch.frames, 18);  // 10 + 7 + 1
  ASSERT_EQ(batch.d_in, InputSize(4));
  ASSERT_EQ(batch.d_out, PoseSize(4));
  ASSERT_EQ(batch.inputs.size(), 3u * 18 * batch.d_in);
  ASSERT_EQ(batch.outputs.size(), 3u * 18 * batch.d_out);
  for (int b = 0; b < 3; ++b) {
    WindowFeatures features = WindowFeaturesOf(corpus, chosen[b], options);
    for (int t = 0; t < batch.frames; ++t) {
      const float* in = batch.inputs.data() + (static_cast<size_t>(b) * 18 + t) * batch.d_in;
      const float* out = batch.outputs.data() + (static_cast<size_t>(b) * 18 + t) * batch.d_out;
      bool is_missing = t >= 10 && t < 10 + missing;
      int nonzero = 0;
      for (int i = 0; i < batch.d_in; ++i) {
        float expected =
            is_missing
                ? 0.0f
                : static_cast<float>((features.inputs[t * batch.d_in + i] - norm.input_mean[i]) /
                                     norm.input_std[i]);
        ASSERT_EQ(in[i], expected) << b << " " << t << " " << i;
        nonzero += in[i] != 0.0f;
      }
      if (!is_missing) {
        EXPECT_GT(nonzero, 10) << t;  // context frames and the target frame (17) are present
      }
      for (int i = 0; i < batch.d_out; ++i) {
        ASSERT_EQ(out[i],
                  static_cast<float>((features.outputs[t * batch.d_out + i] - norm.output_mean[i]) /
                                     norm.output_std[i]));
      }
    }
  }
  // The anchor frame's normalised trajectory is (0 - mean) / std for every window.
  EXPECT_FLOAT_EQ(batch.outputs[9 * batch.d_out + 0],
                  static_cast<float>(-norm.output_mean[0] / norm.output_std[0]));
  EXPECT_NE(ErrorOf([&] { MakeBatch(corpus, chosen, 31, norm, options); }).find("outside 1..30"),
            std::string::npos);
}

TEST(TrainingData, DeterministicShuffleAndResume) {
  std::vector<WindowRef> windows;
  for (int i = 0; i < 10; ++i) windows.push_back({i % 2, i * 5});
  WindowSampler a(windows, 42), b(windows, 42), other(windows, 43);
  std::vector<WindowRef> first_epoch = a.Next(10);
  EXPECT_EQ(first_epoch, b.Next(10));
  EXPECT_NE(first_epoch, other.Next(10));
  // An epoch is a permutation.
  std::vector<int> seen(10, 0);
  for (const WindowRef& w : first_epoch) ++seen[w.start / 5];
  EXPECT_EQ(seen, std::vector<int>(10, 1));
  EXPECT_NE(first_epoch, windows);  // shuffled (10! orders; 42 is not the identity)
  // Batches run across epoch ends; a resumed sampler continues identically.
  std::vector<WindowRef> batch1 = a.Next(4);
  WindowSampler::Position position = a.position();
  EXPECT_EQ(position.epoch, 1u);
  EXPECT_EQ(position.index, 4u);
  std::vector<WindowRef> expected = a.Next(9);  // crosses into epoch 2
  EXPECT_EQ(a.position().epoch, 2u);
  WindowSampler resumed(windows, 42);
  resumed.Seek(position);
  EXPECT_EQ(resumed.Next(9), expected);
  EXPECT_NE(batch1, std::vector<WindowRef>(first_epoch.begin(), first_epoch.begin() + 4));

  std::mt19937_64 rng(7), rng2(7);
  std::set<int> lengths;
  for (int i = 0; i < 2000; ++i) {
    int m = DrawMissingLength(rng);
    EXPECT_EQ(m, DrawMissingLength(rng2));
    lengths.insert(m);
  }
  EXPECT_EQ(*lengths.begin(), 5);
  EXPECT_EQ(*lengths.rbegin(), 30);
  EXPECT_EQ(lengths.size(), 26u);
}

TEST(TrainingData, ValidationSplit) {
  TrainingCorpus corpus = CorpusOf({HandMadeMotion(50), HandMadeMotion(50), HandMadeMotion(50)});
  corpus.takes[0].name = "dance1_subject1";
  corpus.takes[1].name = "walk4_subject1";
  corpus.takes[2].name = "run1_subject2";
  TakeSplit split = SplitTakes(corpus, std::nullopt);
  EXPECT_EQ(split.train, (std::vector<int>{0, 2}));
  EXPECT_EQ(split.validation, (std::vector<int>{1}));
  corpus.takes[1].name = "walk3_subject1";  // no default take: the last one
  split = SplitTakes(corpus, std::nullopt);
  EXPECT_EQ(split.validation, (std::vector<int>{2}));
  split = SplitTakes(corpus, std::vector<std::string>{"dance1_subject1", "run1_subject2"});
  EXPECT_EQ(split.train, (std::vector<int>{1}));
  EXPECT_EQ(split.validation, (std::vector<int>{0, 2}));
  split = SplitTakes(corpus, std::vector<std::string>{});
  EXPECT_EQ(split.train.size(), 3u);
  EXPECT_TRUE(split.validation.empty());
  EXPECT_NE(ErrorOf([&] {
              SplitTakes(corpus, std::vector<std::string>{"walk1_subject5"});
            }).find("validation take 'walk1_subject5' is not among the training files"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] {
              SplitTakes(corpus, std::vector<std::string>{"dance1_subject1", "walk3_subject1",
                                                          "run1_subject2"});
            }).find("no training take left"),
            std::string::npos);
}

TEST(TrainingData, SlerpFillPutsTheInterpolationIntoMissingInputRows) {
  TrainingCorpus corpus = CorpusOf({HandMadeMotion(120, 0.0, 1.0)});
  DataOptions options;
  options.fill = MissingFill::kSlerp;
  EXPECT_NO_THROW(CheckDataOptions(options));
  const std::vector<WindowRef> windows = MakeWindows(corpus, {0}, 5);
  const Normalisation norm = ComputeNormalisation(corpus, windows, options);
  // The statistics are those of the true features: the fill does not change them.
  const Normalisation zeros_norm = ComputeNormalisation(corpus, windows, DataOptions());
  EXPECT_EQ(norm.input_mean, zeros_norm.input_mean);
  EXPECT_EQ(norm.output_std, zeros_norm.output_std);
  const std::vector<WindowRef> chosen = {windows[2], windows[5]};
  const int missing = 6, joints = 4, pose_size = PoseSize(joints), d_in = InputSize(joints);
  const Batch batch = MakeBatch(corpus, chosen, missing, norm, options);
  const Batch zero_batch = MakeBatch(corpus, chosen, missing, norm, DataOptions());
  ASSERT_EQ(batch.d_in, d_in);
  ASSERT_EQ(batch.inputs.size(), zero_batch.inputs.size());
  EXPECT_EQ(batch.outputs, zero_batch.outputs);  // targets do not depend on the fill
  for (int b = 0; b < 2; ++b) {
    const WindowFeatures features = WindowFeaturesOf(corpus, chosen[b], options);
    const double* start = features.inputs.data() + 9 * d_in;
    const double* target = features.inputs.data() + (10 + missing) * d_in;
    const PoseMatrix interpolated = InterpolatePoses(start, target, joints, missing);
    for (int t = 0; t < batch.frames; ++t) {
      const float* in = batch.inputs.data() + (static_cast<size_t>(b) * batch.frames + t) * d_in;
      const float* zero_in =
          zero_batch.inputs.data() + (static_cast<size_t>(b) * batch.frames + t) * d_in;
      const bool is_missing = t >= 10 && t < 10 + missing;
      if (!is_missing) {
        for (int i = 0; i < d_in; ++i) ASSERT_EQ(in[i], zero_in[i]) << t << " " << i;
        continue;
      }
      const int m = t - 10;
      // Pose part: the z-scored interpolation; velocity part: interpolated pose m to m+1 (the
      // last one to the target).
      std::vector<double> velocity(pose_size);
      VelocityOf(interpolated.row(m).data(),
                 m + 1 < missing ? interpolated.row(m + 1).data() : target, joints, 30.0,
                 velocity.data());
      for (int i = 0; i < d_in; ++i) {
        const double raw = i < pose_size ? interpolated(m, i) : velocity[i - pose_size];
        ASSERT_FLOAT_EQ(in[i], static_cast<float>((raw - norm.input_mean[i]) / norm.input_std[i]))
            << t << " " << i;
      }
    }
    // Halfway-ish frame: the trajectory x lies between the start keyframe's (0) and the
    // target's, 3/7 of the way (weights k / (missing + 1)).
    const float* third = batch.inputs.data() + (static_cast<size_t>(b) * batch.frames + 12) * d_in;
    EXPECT_NEAR(third[0] * norm.input_std[0] + norm.input_mean[0], 3.0 / 7.0 * target[0], 1e-4);
    EXPECT_GT(std::fabs(target[0]), 1.0);  // the root moves: the check above is not 0 == 0
  }
  // Without velocities the rows are the poses only.
  DataOptions no_velocity = options;
  no_velocity.velocity = VelocityMode::kNone;
  const std::vector<double> rows = SlerpMissingInputs(
      WindowFeaturesOf(corpus, chosen[0], no_velocity).inputs.data() + 9 * pose_size,
      WindowFeaturesOf(corpus, chosen[0], no_velocity).inputs.data() + 16 * pose_size,
      JointParents(corpus.skeleton), missing, 30.0, no_velocity);
  EXPECT_EQ(rows.size(), static_cast<size_t>(missing) * pose_size);
}

TEST(TrainingData, VelocityFullAddsVelocitiesToTheOutputs) {
  TrainingCorpus corpus = CorpusOf({HandMadeMotion(120, 0.0, 1.0)});
  DataOptions options;
  options.velocity = VelocityMode::kFull;
  EXPECT_NO_THROW(CheckDataOptions(options));
  EXPECT_EQ(InputFeatureCount(22, options), 404);
  EXPECT_EQ(OutputFeatureCount(22, options), 404);
  const int joints = 4, d = InputSize(joints);
  const std::vector<WindowRef> windows = MakeWindows(corpus, {0}, 5);
  const WindowFeatures features = WindowFeaturesOf(corpus, windows[4], options);
  ASSERT_EQ(features.d_out, d);
  EXPECT_EQ(features.outputs, features.inputs);  // every frame's [pose, velocity]
  const Normalisation norm = ComputeNormalisation(corpus, windows, options);
  ASSERT_EQ(norm.output_mean.size(), static_cast<size_t>(d));
  EXPECT_EQ(norm.output_mean, norm.input_mean);
  EXPECT_EQ(norm.output_std, norm.input_std);
  // The root moves faster and faster: its velocity has a real spread, not the clamp.
  EXPECT_GT(norm.output_std[PoseSize(joints)], 1.0);
  const int missing = 9;
  const Batch batch = MakeBatch(corpus, {windows[4], windows[1]}, missing, norm, options);
  ASSERT_EQ(batch.d_out, d);
  for (int t = 0; t < batch.frames; ++t) {
    const float* out = batch.outputs.data() + static_cast<size_t>(t) * d;
    const float* in = batch.inputs.data() + static_cast<size_t>(t) * d;
    const bool is_missing = t >= 10 && t < 10 + missing;
    for (int i = 0; i < d; ++i) {
      ASSERT_EQ(out[i], static_cast<float>((features.outputs[t * d + i] - norm.output_mean[i]) /
                                           norm.output_std[i]));
      if (is_missing) {
        ASSERT_EQ(in[i], 0.0f);
      } else {
        ASSERT_EQ(in[i], out[i]);  // same statistics, same values
      }
    }
  }
}

TEST(TrainingData, LocalPoseSpaceHoldsLocalToParentRotations) {
  const Motion motion = HandMadeMotion(120, 0.0, 1.0);
  TrainingCorpus corpus = CorpusOf({motion});
  DataOptions options;
  options.pose_space = PoseSpace::kLocal;
  EXPECT_NO_THROW(CheckDataOptions(options));
  const int joints = 4, pose_size = PoseSize(joints), d = InputSize(joints);
  const int rot = PoseRotationOffset(joints);
  const std::vector<int> parents = JointParents(corpus.skeleton);
  EXPECT_EQ(parents, (std::vector<int>{-1, 0, 1, 0}));
  const std::vector<WindowRef> windows = MakeWindows(corpus, {0}, 5);
  const WindowRef window = windows[3];
  const WindowFeatures local = WindowFeaturesOf(corpus, window, options);
  const WindowFeatures root = WindowFeaturesOf(corpus, window, DataOptions());
  for (int t = 0; t < local.frames; ++t) {
    const double* l = local.inputs.data() + t * d;
    const double* r = root.inputs.data() + t * d;
    // Trajectory, positions and velocities as in root space.
    for (int i = 0; i < rot; ++i) ASSERT_EQ(l[i], r[i]);
    for (int i = pose_size; i < d; ++i) ASSERT_EQ(l[i], r[i]);
    // The root joint keeps its root-space rotation.
    for (int i = 0; i < 6; ++i) ASSERT_NEAR(l[rot + i], r[rot + i], 1e-9);
    // LeftLeg (joint 2) bends about its Z axis by 10 cos(0.2 f) degrees relative to LeftUpLeg;
    // RightUpLeg (joint 3) never rotates relative to the hips.
    const int f = window.start + t;
    const Vec6 knee = MatrixTo6D(AxisRotation(2, 10 * std::cos(0.2 * f) * kPi / 180.0));
    for (int i = 0; i < 6; ++i) ASSERT_NEAR(l[rot + 12 + i], knee[i], 2e-6) << t;
    const Vec6 identity = MatrixTo6D(Mat3::Identity());
    for (int i = 0; i < 6; ++i) ASSERT_NEAR(l[rot + 18 + i], identity[i], 2e-6) << t;
    // Back to root space.
    std::vector<double> back(pose_size);
    RootPoseOfLocalPose(l, parents, back.data());
    for (int i = 0; i < pose_size; ++i) ASSERT_NEAR(back[i], r[i], 2e-6) << t << " " << i;
    ASSERT_EQ(std::vector<double>(local.outputs.begin() + t * pose_size,
                                  local.outputs.begin() + (t + 1) * pose_size),
              std::vector<double>(l, l + pose_size));
  }
  // Slerp in local space: the velocities are those of the root-space interpolated poses.
  options.fill = MissingFill::kSlerp;
  const int missing = 5;
  const std::vector<double> rows = SlerpMissingInputs(
      local.inputs.data() + 9 * d, local.inputs.data() + 15 * d, parents, missing, 30.0, options);
  const PoseMatrix poses =
      InterpolatePoses(local.inputs.data() + 9 * d, local.inputs.data() + 15 * d, joints, missing);
  std::vector<double> a(pose_size), b(pose_size), velocity(pose_size);
  RootPoseOfLocalPose(poses.row(0).data(), parents, a.data());
  RootPoseOfLocalPose(poses.row(1).data(), parents, b.data());
  VelocityOf(a.data(), b.data(), joints, 30.0, velocity.data());
  for (int i = 0; i < pose_size; ++i) {
    EXPECT_EQ(rows[i], poses(0, i));
    EXPECT_NEAR(rows[pose_size + i], velocity[i], 1e-9);
  }
}

// --max-missing 45: windows of 57 frames, 56 feature frames; the first 41 are the design
// window's exactly (same anchor, same velocity pairs), and batches may now hold 45-frame gaps.
TEST(TrainingData, LongerTrainingGapsLengthenTheWindows) {
  EXPECT_EQ(WindowLengthFor(kMaxMissing), kWindowLength);
  EXPECT_EQ(WindowLengthFor(45), 57);
  EXPECT_EQ(WindowFeatureFramesFor(45), 56);
  EXPECT_EQ(TrainingWindowCount(56, 5, 57), 0);
  EXPECT_EQ(TrainingWindowCount(57, 5, 57), 1);
  EXPECT_EQ(TrainingWindowCount(100, 5, 57), 9);  // 40 + 57 <= 100; 45 + 57 > 100
  TrainingCorpus corpus = CorpusOf({HandMadeMotion(100, 30.0, 2.0), HandMadeMotion(50)});
  EXPECT_EQ(MakeWindows(corpus, {0, 1}, 5, 57).size(), 9u);
  EXPECT_EQ(MakeWindows(corpus, {0, 1}, 5).size(), 12u + 2u);

  DataOptions design, longer;
  longer.max_missing = 45;
  const WindowFeatures short_window = WindowFeaturesOf(corpus, {0, 13}, design);
  const WindowFeatures long_window = WindowFeaturesOf(corpus, {0, 13}, longer);
  ASSERT_EQ(short_window.frames, 41);
  ASSERT_EQ(long_window.frames, 56);
  for (size_t i = 0; i < short_window.inputs.size(); ++i)
    ASSERT_DOUBLE_EQ(long_window.inputs[i], short_window.inputs[i]) << i;
  for (size_t i = 0; i < short_window.outputs.size(); ++i)
    ASSERT_DOUBLE_EQ(long_window.outputs[i], short_window.outputs[i]) << i;
  // A 57-frame window at start 44 runs past the 100 frames.
  EXPECT_NE(ErrorOf([&] {
              WindowFeaturesOf(corpus, {0, 44}, longer);
            }).find("runs past"),
            std::string::npos);

  const Normalisation norm = ComputeNormalisation(corpus, MakeWindows(corpus, {0}, 5, 57), longer);
  const Batch batch = MakeBatch(corpus, {{0, 0}, {0, 40}}, 45, norm, longer);
  EXPECT_EQ(batch.frames, 56);
  EXPECT_EQ(batch.missing, 45);
  EXPECT_NE(ErrorOf([&] {
              MakeBatch(corpus, {{0, 0}}, 45, norm, design);
            }).find("missing length 45 is outside 1..30"),
            std::string::npos);

  std::mt19937_64 rng(3);
  std::set<int> lengths;
  for (int i = 0; i < 4000; ++i) lengths.insert(DrawMissingLength(rng, 45));
  EXPECT_EQ(*lengths.begin(), 5);
  EXPECT_EQ(*lengths.rbegin(), 45);
  EXPECT_EQ(lengths.size(), 41u);

  auto refused = [](int max_missing) {
    DataOptions o;
    o.max_missing = max_missing;
    return ErrorOf([&] { CheckDataOptions(o); });
  };
  EXPECT_EQ(refused(5), "(no error)");
  EXPECT_EQ(refused(kMaxMissingLimit), "(no error)");
  EXPECT_EQ(refused(4), "--max-missing must be in 5..120, not 4");
  EXPECT_EQ(refused(121), "--max-missing must be in 5..120, not 121");
}

TEST(TrainingData, UnimplementedSwitchesAreRefused) {
  DataOptions options;
  EXPECT_NO_THROW(CheckDataOptions(options));
  options.velocity = VelocityMode::kNone;
  EXPECT_NO_THROW(CheckDataOptions(options));
  EXPECT_EQ(InputFeatureCount(22, options), 202);
  options.velocity = VelocityMode::kInput;
  EXPECT_EQ(InputFeatureCount(22, options), 404);
  EXPECT_EQ(OutputFeatureCount(22, options), 202);
  auto refused = [](DataOptions o) { return ErrorOf([&] { CheckDataOptions(o); }); };
  DataOptions o;
  o.pose_space = ParsePoseSpace("local");
  o.velocity = ParseVelocityMode("full");
  o.fill = ParseMissingFill("slerp");
  o.keyframe_position = true;
  EXPECT_EQ(refused(o), "(no error)");
  o = DataOptions();
  o.window_offset = 0;
  EXPECT_NE(refused(o).find("--window-offset must be at least 1"), std::string::npos);
  EXPECT_NE(ErrorOf([] { ParsePoseSpace("world"); }).find("root or local"), std::string::npos);
  EXPECT_NE(ErrorOf([] { ParseVelocityMode("output"); }).find("none, input or full"),
            std::string::npos);
}

}  // namespace

// --gap-draw uniform is the design's draw, the one every run before the option made (the same
// lengths from the same generator state).
TEST(GapDraw, UniformIsTheDesignsDraw) {
  std::mt19937_64 rng(11), reference(11);
  for (int i = 0; i < 1000; ++i) {
    const int m = DrawMissingLength(rng, 45, GapDraw::kUniform);
    EXPECT_EQ(m, std::uniform_int_distribution<int>(kMinMissing, 45)(reference));
  }
  EXPECT_EQ(rng, reference);
  std::mt19937_64 a(5), b(5);
  for (int i = 0; i < 100; ++i) EXPECT_EQ(DrawMissingLength(a), DrawMissingLength(b, kMaxMissing));
}

// --gap-draw inverse: length M in 5..max with probability (1/M) / sum(1/k), each within 5
// standard deviations over 400,000 draws; one 64-bit number per draw, so a resumed generator
// goes on with the same lengths.
TEST(GapDraw, InverseDrawsEachLengthInProportionToOneOverIt) {
  for (int max_missing : {45, 30, 5}) {
    std::mt19937_64 rng(21);
    const int draws = 400000;
    std::vector<int> count(max_missing + 1, 0);
    for (int i = 0; i < draws; ++i) {
      const int m = DrawMissingLength(rng, max_missing, GapDraw::kInverse);
      ASSERT_GE(m, kMinMissing);
      ASSERT_LE(m, max_missing);
      ++count[m];
    }
    std::mt19937_64 consumed(21);
    consumed.discard(draws);
    EXPECT_EQ(rng, consumed);
    double total = 0;
    for (int m = kMinMissing; m <= max_missing; ++m) total += 1.0 / m;
    for (int m = kMinMissing; m <= max_missing; ++m) {
      const double p = (1.0 / m) / total;
      EXPECT_NEAR(count[m], p * draws, 5 * std::sqrt(draws * p * (1 - p)) + 1e-9)
          << "length " << m << " of 5.." << max_missing;
    }
  }
  // 5..45: five-frame gaps nine times as often as 45-frame ones; 5..15 in about 54 % of steps.
  double total = 0, short_gaps = 0;
  for (int m = kMinMissing; m <= 45; ++m) total += 1.0 / m;
  for (int m = kMinMissing; m <= 15; ++m) short_gaps += 1.0 / m;
  EXPECT_NEAR(short_gaps / total, 0.54, 0.01);
  EXPECT_NEAR((1.0 / 5) / total, 0.086, 0.001);

  EXPECT_EQ(ParseGapDraw("uniform"), GapDraw::kUniform);
  EXPECT_EQ(ParseGapDraw("inverse"), GapDraw::kInverse);
  EXPECT_STREQ(GapDrawName(GapDraw::kInverse), "inverse");
  EXPECT_EQ(ErrorOf([] { ParseGapDraw("log"); }), "--gap-draw 'log': expected uniform or inverse");
}

}  // namespace silk
