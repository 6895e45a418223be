// Animator control end to end: silk fill --key keeps the keys bit for bit (feature
// streams and BVH), --root keep gives the input's trajectory, bad requests are one line and no
// file, a tiny model trained with --extra-keys / --known-root takes both, silk eval scores
// --keys mid and --root keep with the foot-skate column, silk draw marks the keys red.

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "dataio/bvh.h"
#include "dataio/feature_stream.h"
#include "lib/model/model_file.h"
#include "lib/util/atomic_file.h"
#include "lib/windows/layout.h"
#include "tests/cli_harness.h"

namespace silk {
namespace {

namespace fs = std::filesystem;

const std::string kData = SILK_SHARED_DATA;
const std::string kExample = std::string(SILK_SOURCE_DIR) + "/tests/data/example.bvh";
const std::string kTmp =
    std::string(SILK_TEST_TMP) + "/cli_control_" + std::to_string(getpid()) + "_";

using Result = test::ShellResult;

Result Bash(const std::string& line) { return test::RunShell(line, kTmp + "stderr.txt"); }

// The motion lines of a BVH text (after "Frame Time").
std::vector<std::string> MotionLines(const std::string& bvh) {
  std::istringstream in(bvh);
  std::vector<std::string> lines;
  std::string line;
  bool motion = false;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (motion) lines.push_back(line);
    if (line.rfind("Frame Time", 0) == 0) motion = true;
  }
  return lines;
}

// The raw float32 bytes of frame f of a feature stream.
std::string FrameBytes(const std::string& stream, int f) {
  const FeatureClip clip = ParseFeatureStream(stream, "stream");
  const size_t pose = clip.poses.cols() * 4;
  return stream.substr(stream.size() - (clip.poses.rows() - f) * pose, pose);
}

TEST(CliControl, InterpolationKeepsKeysBitForBit) {
  const std::string feat = kTmp + "example.feat";
  ASSERT_EQ(Bash("$SILK bvh2feat " + kExample + " -o " + feat).exit_code, 0);
  const Result r =
      Bash("$SILK fill " + feat + " --gap 100:130 --key 110,121 --interp -o " + kTmp + "keys.feat");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string in = ReadWholeFile(feat), out = ReadWholeFile(kTmp + "keys.feat");
  EXPECT_EQ(FrameBytes(out, 110), FrameBytes(in, 110));
  EXPECT_EQ(FrameBytes(out, 121), FrameBytes(in, 121));
  EXPECT_NE(FrameBytes(out, 115), FrameBytes(in, 115));
  // BVH: the key frames' motion lines are the input's, the others generated.
  const Result b = Bash("$SILK fill " + kExample + " --gap 100:130 --key 115 --interp");
  ASSERT_EQ(b.exit_code, 0) << b.err;
  const std::vector<std::string> bin = MotionLines(ReadWholeFile(kExample)),
                                 bout = MotionLines(b.out);
  ASSERT_EQ(bin.size(), bout.size());
  const Motion min = ParseBvh(ReadWholeFile(kExample), "in"), mout = ParseBvh(b.out, "out");
  for (int c = 0; c < min.skeleton.channel_count(); ++c)
    EXPECT_EQ(mout.frame(115)[c], min.frame(115)[c]) << c;
  EXPECT_NE(bout[110], bin[110]);
}

TEST(CliControl, RootKeepFollowsTheInputTrajectory) {
  const std::string feat = kTmp + "example.feat";
  ASSERT_EQ(Bash("$SILK bvh2feat " + kExample + " -o " + feat).exit_code, 0);
  const Result r =
      Bash("$SILK fill " + feat + " --gap 100:130 --root keep --interp -o " + kTmp + "root.feat");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const FeatureClip in = ParseFeatureStream(ReadWholeFile(feat), "in");
  const FeatureClip out = ParseFeatureStream(ReadWholeFile(kTmp + "root.feat"), "out");
  for (int f = 101; f < 130; ++f)
    for (int c = 0; c < 4; ++c) EXPECT_EQ(out.poses(f, c), in.poses(f, c)) << f;
}

// A tiny model without the known-mask inputs (as any model trained without --extra-keys or
// --known-root).
std::string TrainModelWithoutMask() {
  const std::string model = kTmp + "without_mask.safetensors";
  for (const char* suffix : {"", ".resume", ".log.csv"}) fs::remove(model + suffix);
  const Result r = Bash("$SILK train --data " + kData +
                        "/lafan1/walk4_subject1.bvh --validation-takes \"\" --preset tiny "
                        "--steps 2 --batch 4 --warmup 2 -o " +
                        model);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return model;
}

TEST(CliControl, BadRequestsAreOneLineAndNoFile) {
  const std::string out = kTmp + "never.bvh";
  const std::string without_mask = TrainModelWithoutMask();
  struct Case {
    std::string options, message;
  };
  const std::vector<Case> cases = {
      {"--key 140 --interp", "--key 140 is not inside a gap"},
      {"--key 100 --interp", "--key 100 is a keyframe of gap 100:130 already"},
      {"--key 130 --interp", "--key 130 is a keyframe of gap 100:130 already"},
      {"--key 11x --interp", "--key '11x': expected frame numbers"},
      {"--root " + kData + "/bandai-namco-1/dataset-1_bow_active_001.bvh --interp",
       ": another skeleton than the input: "},
      {"--root " + kTmp + "missing.bvh --interp", "missing.bvh"},
      {"--key 115 --model " + without_mask, "has no known-mask inputs"},
      {"--foot-lock sometimes --interp", "--foot-lock 'sometimes': expected auto or off"},
  };
  for (const Case& c : cases) {
    fs::remove(out);
    const Result r = Bash("$SILK fill " + kExample + " --gap 100:130 " + c.options + " -o " + out);
    EXPECT_NE(r.exit_code, 0) << c.options;
    EXPECT_EQ(test::StderrLines(r.err), 1) << c.options << ": " << r.err;
    EXPECT_NE(r.err.find(c.message), std::string::npos) << c.options << ": " << r.err;
    EXPECT_FALSE(fs::exists(out)) << c.options;
  }
}

TEST(CliControl, FootLockLowersNothingOutsideTheGap) {
  const Result r = Bash("$SILK fill " + kExample + " --gap 100:130 --interp --foot-lock auto");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // Outside the gap the channels are the input's (the BVH writer's 6 decimals, docs/fill.md).
  const Motion in = ParseBvh(ReadWholeFile(kExample), "in"), out = ParseBvh(r.out, "out");
  ASSERT_EQ(in.frame_count, out.frame_count);
  for (int f = 0; f < in.frame_count; ++f) {
    if (f > 100 && f < 130) continue;
    for (int c = 0; c < in.skeleton.channel_count(); ++c)
      ASSERT_NEAR(out.frame(f)[c], in.frame(f)[c], 1.5e-6) << f << " " << c;
  }
}

// The shipped model (the default) has the known-mask inputs: its keys and root path are the
// input's bit for bit, and with them its gap is closer to the clip than without.
TEST(CliControl, ShippedModelKeepsKeysAndTheRootPath) {
  const std::string feat = kTmp + "shipped_in.feat";
  ASSERT_EQ(Bash("$SILK bvh2feat " + kExample + " -o " + feat).exit_code, 0);
  Result r = Bash("$SILK fill " + feat + " --gap 100:130 --key 112,120 --root keep -o " + kTmp +
                  "shipped_keys.feat");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = Bash("$SILK fill " + feat + " --gap 100:130 -o " + kTmp + "shipped_plain.feat");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string in = ReadWholeFile(feat), keyed = ReadWholeFile(kTmp + "shipped_keys.feat");
  EXPECT_EQ(FrameBytes(keyed, 112), FrameBytes(in, 112));
  EXPECT_EQ(FrameBytes(keyed, 120), FrameBytes(in, 120));
  const FeatureClip a = ParseFeatureStream(in, "in"), b = ParseFeatureStream(keyed, "keyed"),
                    c = ParseFeatureStream(ReadWholeFile(kTmp + "shipped_plain.feat"), "plain");
  double keyed_error = 0, plain_error = 0;
  for (int f = 101; f < 130; ++f) {
    for (int k = 0; k < 4; ++k) EXPECT_EQ(b.poses(f, k), a.poses(f, k)) << f;
    for (int k = 4; k < a.poses.cols(); ++k) {
      keyed_error += std::fabs(b.poses(f, k) - a.poses(f, k));
      plain_error += std::fabs(c.poses(f, k) - a.poses(f, k));
    }
  }
  std::printf("gap 100:130, mean |pose - input|: keys 112,120 + root %.4f, nothing given %.4f\n",
              keyed_error / (29.0 * (a.poses.cols() - 4)),
              plain_error / (29.0 * (a.poses.cols() - 4)));
  EXPECT_LT(keyed_error, 0.8 * plain_error);
}

// A tiny model with the known-mask inputs: fill with keys and a root path, eval --keys mid and
// --root keep (with the foot-skate column and the foot-lock row), draw the keys.
TEST(CliControl, TinyControlModelFillsEvaluatesAndDraws) {
  const std::string model = kTmp + "control.safetensors";
  for (const char* suffix : {"", ".resume", ".log.csv"}) fs::remove(model + suffix);
  Result r = Bash("$SILK train --data " + kData + "/lafan1/walk4_subject1.bvh " + kData +
                  "/lafan1/push1_subject2.bvh --validation-takes \"\" --preset tiny --steps 20 "
                  "--batch 8 --warmup 10 --log-every 10 --extra-keys 0.5 --known-root 0.5 -o " +
                  model);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const ModelFile file = LoadModelFile(model);
  EXPECT_EQ(file.meta.feature_layout.at("known_mask"), true);
  DataOptions control;
  control.known_mask = true;
  EXPECT_EQ(file.meta.config.d_in, InputFeatureCount(22, control));

  const std::string feat = kTmp + "example.feat";
  ASSERT_EQ(Bash("$SILK bvh2feat " + kExample + " -o " + feat).exit_code, 0);
  r = Bash("$SILK fill " + feat +
           " --gap 100:130 --key 112,120 --root keep --foot-lock auto "
           "--model " +
           model + " -o " + kTmp + "model.feat");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string in = ReadWholeFile(feat), out = ReadWholeFile(kTmp + "model.feat");
  EXPECT_EQ(FrameBytes(out, 112), FrameBytes(in, 112));
  EXPECT_EQ(FrameBytes(out, 120), FrameBytes(in, 120));
  const FeatureClip a = ParseFeatureStream(in, "in"), b = ParseFeatureStream(out, "out");
  for (int f = 101; f < 130; ++f)
    for (int c = 0; c < 4; ++c) EXPECT_EQ(b.poses(f, c), a.poses(f, c)) << f;
  // --root FILE of the same skeleton (the clip itself: the same path).
  r = Bash("$SILK fill " + feat + " --gap 100:130 --root " + kExample + " --model " + model +
           " -o " + kTmp + "file.feat");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const FeatureClip c = ParseFeatureStream(ReadWholeFile(kTmp + "file.feat"), "file");
  for (int f = 101; f < 130; ++f)
    for (int k = 0; k < 4; ++k) EXPECT_NEAR(c.poses(f, k), a.poses(f, k), 1e-4) << f;

  r = Bash("$SILK eval --data " + kData +
           "/lafan1 --lengths 5,15 --keys mid --foot-lock auto "
           "--json --model " +
           model);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j.at("keys"), "mid");
  EXPECT_EQ(j.at("feet"), (std::vector<std::string>{"LeftFoot", "RightFoot"}));
  std::vector<std::string> names;
  for (const auto& m : j.at("methods")) {
    names.push_back(m.at("name"));
    for (double v : m.at("foot_skate")) EXPECT_GE(v, 0.0) << m.at("name");
    for (long long n : m.at("contact_frames")) EXPECT_GT(n, 100) << m.at("name");
  }
  const std::string name = fs::path(model).filename().string();
  EXPECT_EQ(names, (std::vector<std::string>{"ground truth", "zero-velocity", "interpolation", name,
                                             name + " + foot-lock"}));
  const auto& gt = j.at("methods")[0];
  EXPECT_NEAR(gt.at("l2p")[0].get<double>(), 0.0, 1e-9);
  // Foot lock lowers the model's skate.
  EXPECT_LT(j.at("methods")[4].at("foot_skate")[1].get<double>(),
            j.at("methods")[3].at("foot_skate")[1].get<double>());

  r = Bash("$SILK eval --data " + kData + "/lafan1 --lengths 15 --root keep --model " + model);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("given inside the gap: the ground truth's root path (--root keep)"),
            std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("foot skate (cm/frame)"), std::string::npos);
  EXPECT_NE(r.out.find("ground truth"), std::string::npos);

  // A model without the mask cannot be scored with a key.
  r = Bash("$SILK eval --data " + kData + "/lafan1 --lengths 5 --keys mid --model " +
           TrainModelWithoutMask());
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("no known-mask inputs"), std::string::npos) << r.err;
}

TEST(CliControl, DrawMarksKeysRed) {
  // Frames 100 (a), 115 (the key) and 130 (b) are drawn red whatever --every picks.
  const Result r =
      Bash("$SILK draw " + kExample + " --gap 100:130 --key 115 --frames 100:130 --every 100");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (int f : {100, 115, 130})
    EXPECT_NE(r.out.find("data-frame=\"" + std::to_string(f) + "\" stroke=\"#d62728\""),
              std::string::npos)
        << f;
  const Result bad =
      Bash("$SILK draw " + kExample + " --gap 100:130 --key 100 -o " + kTmp + "never.svg");
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_EQ(test::StderrLines(bad.err), 1) << bad.err;
  EXPECT_FALSE(fs::exists(kTmp + "never.svg"));
}

}  // namespace
}  // namespace silk
