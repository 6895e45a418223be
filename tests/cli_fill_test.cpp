// silk fill end to end through bash pipes on the LaFAN1 fixture tests/data/example.bvh
// (300 frames).

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "dataio/bvh.h"
#include "dataio/feature_stream.h"
#include "dataio/fk.h"
#include "lib/util/atomic_file.h"
#include "tests/cli_harness.h"

namespace silk {
namespace {

const std::string kExample = std::string(SILK_SOURCE_DIR) + "/tests/data/example.bvh";
const std::string kTmp = std::string(SILK_TEST_TMP) + "/cli_fill_";

using Result = test::ShellResult;

// Runs a bash command line (with pipefail) in which "silk" stands for the executable.
Result Bash(const std::string& line) {
  return test::RunShell(test::WithSilk(line), kTmp + "stderr.txt");
}

bool Exists(const std::string& path) { return std::ifstream(path).good(); }

int LineCount(const std::string& text) {
  int lines = 0;
  for (char c : text) lines += c == '\n';
  return lines;
}

// |a - b| with multiples of 360 removed.
double AngleStep(double a, double b) {
  const double d = std::fmod(std::abs(a - b), 360.0);
  return std::min(d, 360.0 - d);
}

TEST(CliFill, InterpolatedBvhGapKeepsEveryOtherFrameAndIsContinuous) {
  const std::string out = kTmp + "gap.bvh";
  std::remove(out.c_str());
  const Result r = Bash("silk fill " + kExample + " --gap 100:130 --interp -o " + out);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err, "silk fill: filled 1 gap (29 frames) with interpolation\n");
  EXPECT_TRUE(r.out.empty());
  const Motion input = ReadBvhFile(kExample);
  const Motion filled = ReadBvhFile(out);
  ASSERT_EQ(filled.frame_count, 300);
  ASSERT_TRUE(filled.skeleton == input.skeleton);
  EXPECT_DOUBLE_EQ(filled.frame_time, input.frame_time);
  const int channels = input.skeleton.channel_count();
  for (int f = 0; f < 300; ++f) {
    double largest_change = 0.0;
    for (int c = 0; c < channels; ++c) {
      const double change = std::abs(filled.frame(f)[c] - input.frame(f)[c]);
      largest_change = std::max(largest_change, change);
      if (f <= 100 || f >= 130) {
        ASSERT_LE(change, 1e-6) << "frame " << f << " channel " << c;
      }
    }
    if (f > 100 && f < 130) {
      EXPECT_GT(largest_change, 1e-3) << "frame " << f << " unchanged";
    }
  }
  // No jump > 90 in any channel from frame 100 through the gap; into the keyframe 130 (passed
  // through as it is) no jump > 90 up to whole turns.
  for (int f = 101; f < 130; ++f) {
    for (int c = 0; c < channels; ++c) {
      ASSERT_LT(std::abs(filled.frame(f)[c] - filled.frame(f - 1)[c]), 90.0) << f << " " << c;
    }
  }
  for (int c = 0; c < channels; ++c) {
    EXPECT_LT(AngleStep(filled.frame(130)[c], filled.frame(129)[c]), 90.0) << c;
  }
  // The root position is the LERP of frames 100 and 130 (to the writer's 6 decimals).
  for (int k = 1; k < 30; ++k) {
    for (int c = 0; c < 3; ++c) {
      const double expected =
          input.frame(100)[c] + k / 30.0 * (input.frame(130)[c] - input.frame(100)[c]);
      EXPECT_NEAR(filled.frame(100 + k)[c], expected, 2e-6);
    }
  }
}

TEST(CliFill, SeveralGapsOfAnyLengthInOneCall) {
  const std::string out = kTmp + "gaps.bvh";
  const Result r =
      Bash("silk fill --gap 150:241 --interp --gap 20:50 -o " + out + " < " + kExample);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err, "silk fill: filled 2 gaps (29 + 90 frames) with interpolation\n");
  const Motion input = ReadBvhFile(kExample);
  const Motion filled = ReadBvhFile(out);
  ASSERT_EQ(filled.frame_count, 300);
  int changed = 0;
  for (int f = 0; f < 300; ++f) {
    const bool generated = (f > 20 && f < 50) || (f > 150 && f < 241);
    double largest_change = 0.0;
    for (int c = 0; c < input.skeleton.channel_count(); ++c) {
      largest_change = std::max(largest_change, std::abs(filled.frame(f)[c] - input.frame(f)[c]));
    }
    if (!generated) {
      EXPECT_LE(largest_change, 1e-6) << f;
    }
    changed += generated && largest_change > 1e-3;
  }
  EXPECT_EQ(changed, 29 + 90);
}

TEST(CliFill, PipeBvhToFeaturesThroughFillBackToBvh) {
  const std::string out = kTmp + "pipe.bvh";
  const std::string reference = kTmp + "pipe_reference.bvh";
  const Result r = Bash("silk bvh2feat " + kExample +
                        " | silk fill --gap 20:50 --interp | silk feat2bvh > " + out);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err, "silk fill: filled 1 gap (29 frames) with interpolation\n");
  ASSERT_EQ(Bash("silk bvh2feat " + kExample + " | silk feat2bvh > " + reference).exit_code, 0);
  const Motion filled = ReadBvhFile(out);
  const Motion unfilled = ReadBvhFile(reference);
  const Motion input = ReadBvhFile(kExample);
  ASSERT_EQ(filled.frame_count, 300);
  ASSERT_TRUE(filled.skeleton == input.skeleton);
  for (int f = 0; f < 300; ++f) {
    const GlobalPose got = GlobalPoseOf(filled, f);
    const GlobalPose want = GlobalPoseOf(unfilled, f);
    double largest = 0.0;
    for (int j = 0; j < input.skeleton.joint_count(); ++j) {
      largest = std::max(largest, (got.position[j] - want.position[j]).norm());
    }
    if (f <= 20 || f >= 50) {
      EXPECT_LT(largest, 1e-4) << "frame " << f;
    } else {
      EXPECT_GT(largest, 0.1) << "frame " << f;  // generated, not the original pose
    }
  }
}

TEST(CliFill, FeatureStreamFramesOutsideTheGapAreBitExact) {
  const std::string in = kTmp + "in.feat";
  const std::string out = kTmp + "out.feat";
  ASSERT_EQ(Bash("silk bvh2feat " + kExample + " -o " + in).exit_code, 0);
  const Result r = Bash("silk fill " + in + " --gap 60:150 --interp -o " + out);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const FeatureClip original = ReadFeatureStreamFile(in);
  const FeatureClip filled = ReadFeatureStreamFile(out);
  EXPECT_EQ(FeatureStreamHeaderJson(filled.header), FeatureStreamHeaderJson(original.header));
  ASSERT_EQ(filled.poses.rows(), 300);
  for (int f = 0; f < 300; ++f) {
    if (f <= 60 || f >= 150) {
      EXPECT_EQ(filled.poses.row(f), original.poses.row(f)) << f;
    } else {
      EXPECT_FALSE(filled.poses.row(f).isApprox(original.poses.row(f), 1e-4)) << f;
      EXPECT_NEAR(std::hypot(filled.poses(f, 2), filled.poses(f, 3)), 1.0, 1e-6) << f;
    }
  }
  // The trajectory position is the LERP of frames 60 and 150 (float32 storage).
  const double w = 45.0 / 90.0;
  EXPECT_NEAR(filled.poses(105, 0), (1 - w) * original.poses(60, 0) + w * original.poses(150, 0),
              1e-3);
}

// `silk fill IN --gap 100:130 OPTION -o OUT` with a bad option value: exit 1, the one line
// `message`, no OUT.
void ExpectBadValueRefused(const std::string& in, const std::string& option,
                           const std::string& message, const std::string& out_name) {
  const std::string out = kTmp + out_name;
  const Result bad = Bash("silk fill " + in + " --gap 100:130 " + option + " -o " + out);
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_EQ(test::StderrLines(bad.err), 1) << bad.err;
  EXPECT_NE(bad.err.find(message), std::string::npos) << bad.err;
  EXPECT_FALSE(std::filesystem::exists(out));
}

TEST(CliFill, EndCorrectionChangesOnlyTheGapAndMeetsTheGivenFrames) {
  const std::string in = kTmp + "ends_in.feat";
  ASSERT_EQ(Bash("silk bvh2feat " + kExample + " -o " + in).exit_code, 0);
  const FeatureClip original = ReadFeatureStreamFile(in);
  // [0], [1]: on and off with the default mirror average; [2], [3]: the same with one fill.
  FeatureClip filled[4];
  const char* settings[4] = {"--end-correction on", "--end-correction off",
                             "--mirror-average off --end-correction on",
                             "--mirror-average off --end-correction off"};
  for (int i = 0; i < 4; ++i) {
    const std::string out = kTmp + "ends_" + std::to_string(i) + ".feat";
    const Result r = Bash("silk fill " + in + " --gap 100:130 " + settings[i] + " -o " + out);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    filled[i] = ReadFeatureStreamFile(out);
  }
  const FeatureClip* single = filled + 2;
  // The default is on.
  ASSERT_EQ(Bash("silk fill " + in + " --gap 100:130 -o " + kTmp + "ends_default.feat").exit_code,
            0);
  EXPECT_EQ(ReadFeatureStreamFile(kTmp + "ends_default.feat").poses, filled[0].poses);
  for (int f = 0; f < 300; ++f) {
    if (f <= 100 || f >= 130) {
      EXPECT_EQ(filled[0].poses.row(f), original.poses.row(f)) << f;
      EXPECT_EQ(filled[1].poses.row(f), original.poses.row(f)) << f;
    } else {
      EXPECT_NE(filled[0].poses.row(f), filled[1].poses.row(f)) << f;
    }
  }
  // What the correction adds is the model's error at frames 100 and 130 blended linearly over
  // the gap (docs/fill.md), whatever the model. With one fill, in the root-space joint positions
  // (columns 4 .. 4 + 3J, which the world placement does not move), on - off is affine in the
  // frame (to the streams' float32) and not constant. (The mirror average maps each mirrored fill
  // back through the pelvis's heading, which is not linear, so this holds for one fill only.
  // That the correction brings a gap closer to the truth is the model's part, measured over 24
  // gaps of a real take in data_end_correction_test; one gap's step at its ends went either
  // way with the shipped models.)
  auto added = [&](int f) -> Eigen::RowVectorXd {
    return single[0].poses.row(f).segment(4, 66) - single[1].poses.row(f).segment(4, 66);
  };
  const Eigen::RowVectorXd first = added(101), last = added(129);
  EXPECT_GT((first - last).norm(), 0.1);  // a blend of two errors, not one offset
  for (int f = 102; f < 129; ++f) {
    const double w = (f - 101) / 28.0;
    EXPECT_LT((added(f) - ((1 - w) * first + w * last)).cwiseAbs().maxCoeff(), 1e-4) << f;
  }
  ExpectBadValueRefused(in, "--end-correction maybe",
                        "--end-correction 'maybe': expected on or off", "ends_bad.feat");
}

// --mirror-average (docs/fill.md, "Mirror average"): auto, the default, averages for LaFAN1's
// symmetric rig; off is the single fill; only the gap changes. A model of an asymmetric rig
// (Bandai Namco's, a tiny one trained here) fills once under auto and is refused under on.
TEST(CliFill, MirrorAverageIsTheDefaultChangesOnlyTheGapAndNeedsASymmetricRig) {
  const std::string in = kTmp + "mirror_in.feat";
  ASSERT_EQ(Bash("silk bvh2feat " + kExample + " -o " + in).exit_code, 0);
  const FeatureClip original = ReadFeatureStreamFile(in);
  PoseMatrix filled[3];
  const char* settings[3] = {"", " --mirror-average on", " --mirror-average off"};
  for (int i = 0; i < 3; ++i) {
    const std::string out = kTmp + "mirror_" + std::to_string(i) + ".feat";
    const Result r = Bash("silk fill " + in + " --gap 100:130" + settings[i] + " -o " + out);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    filled[i] = ReadFeatureStreamFile(out).poses;
  }
  EXPECT_EQ(filled[0], filled[1]);
  for (int f = 0; f < 300; ++f) {
    if (f <= 100 || f >= 130) {
      EXPECT_EQ(filled[0].row(f), original.poses.row(f)) << f;
      EXPECT_EQ(filled[2].row(f), original.poses.row(f)) << f;
    } else {
      EXPECT_GT((filled[0].row(f) - filled[2].row(f)).cwiseAbs().maxCoeff(), 1e-4) << f;
    }
  }
  ExpectBadValueRefused(in, "--mirror-average maybe",
                        "--mirror-average 'maybe': expected auto, on or off", "mirror_bad.feat");

  const std::string bandai = std::string(SILK_SHARED_DATA) + "/bandai-namco-1/";
  const std::string model = kTmp + "mirror_bandai.safetensors";
  std::filesystem::remove(model);
  std::filesystem::remove(model + ".resume");
  const Result trained = Bash("silk train --data " + bandai + "dataset-1_bow_active_001.bvh " +
                              bandai + "dataset-1_bye_active_001.bvh --validation-takes \"\" " +
                              "--preset tiny --batch 4 --steps 2 -o " + model);
  ASSERT_EQ(trained.exit_code, 0) << trained.err;
  const std::string clip = bandai + "dataset-1_bow_active_001.bvh --gap 20:40 --model " + model;
  const std::string out = kTmp + "mirror_bandai.bvh";
  std::filesystem::remove(out);
  const Result refused = Bash("silk fill " + clip + " --mirror-average on -o " + out);
  EXPECT_EQ(refused.exit_code, 1);
  EXPECT_EQ(test::StderrLines(refused.err), 1) << refused.err;
  EXPECT_NE(refused.err.find("--mirror-average: the skeleton is not left/right symmetric"),
            std::string::npos)
      << refused.err;
  EXPECT_FALSE(std::filesystem::exists(out));
  const Result automatic = Bash("silk fill " + clip + " -o " + out);
  ASSERT_EQ(automatic.exit_code, 0) << automatic.err;
  const Result single = Bash("silk fill " + clip + " --mirror-average off -o " + out + ".off.bvh");
  ASSERT_EQ(single.exit_code, 0) << single.err;
  EXPECT_EQ(ReadBvhFile(out).values, ReadBvhFile(out + ".off.bvh").values);  // auto: one fill
}

TEST(CliFill, OutputFormatFromSuffixOptionOrInput) {
  const std::string feat = kTmp + "format.feat";
  ASSERT_EQ(Bash("silk bvh2feat " + kExample + " -o " + feat).exit_code, 0);
  const std::string gap = " --gap 20:50 --interp";
  EXPECT_TRUE(LooksLikeBvh(Bash("silk fill " + kExample + gap).out));
  EXPECT_TRUE(LooksLikeFeatureStream(Bash("silk fill " + feat + gap).out));
  EXPECT_TRUE(
      LooksLikeFeatureStream(Bash("silk fill " + kExample + gap + " --output-format feat").out));
  EXPECT_TRUE(LooksLikeBvh(Bash("silk fill - " + gap + " --output-format bvh < " + feat).out));
  const std::string to_feat = kTmp + "format_out.stream";
  const std::string to_bvh = kTmp + "format_out.BVH";
  ASSERT_EQ(Bash("silk fill " + kExample + gap + " -o " + to_feat).exit_code, 0);
  ASSERT_EQ(Bash("silk fill " + feat + gap + " -o " + to_bvh).exit_code, 0);
  EXPECT_TRUE(LooksLikeFeatureStream(ReadWholeFile(to_feat)));
  EXPECT_TRUE(LooksLikeBvh(ReadWholeFile(to_bvh)));
  // BVH in, features out = the features of the filled BVH.
  const std::string filled_bvh = kTmp + "format_filled.bvh";
  ASSERT_EQ(Bash("silk fill " + kExample + gap + " -o " + filled_bvh).exit_code, 0);
  const FeatureClip direct = ReadFeatureStreamFile(to_feat);
  const FeatureClip via_bvh = ParseFeatureStream(Bash("silk bvh2feat " + filled_bvh).out, "pipe");
  ASSERT_EQ(direct.poses.rows(), via_bvh.poses.rows());
  EXPECT_LT((direct.poses - via_bvh.poses).cwiseAbs().maxCoeff(), 1e-3);
}

TEST(CliFill, ErrorsExitNonZeroWithOneLineAndNoOutput) {
  const std::string feat = kTmp + "errors.feat";
  ASSERT_EQ(Bash("silk bvh2feat " + kExample + " -o " + feat).exit_code, 0);
  const std::string truncated_feat = kTmp + "errors_truncated.feat";
  const std::string truncated_bvh = kTmp + "errors_truncated.bvh";
  ASSERT_EQ(Bash("head -c 5000 " + feat + " > " + truncated_feat).exit_code, 0);
  ASSERT_EQ(Bash("head -c 3000 " + kExample + " > " + truncated_bvh).exit_code, 0);
  const std::string readme = std::string(SILK_SOURCE_DIR) + "/tests/data/README.md";
  const std::string ex = kExample + " ";
  // The default model (used without --model) is missing.
  setenv("SILK_MODEL", "/nonexistent/silk-model.safetensors", 1);
  const std::vector<std::pair<std::string, std::string>> cases = {
      {ex + "--gap 20-50 --interp", "--gap '20-50': expected A:B"},
      {ex + "--gap 20:50x --interp", "--gap '20:50x': expected A:B"},
      {ex + "--gap 5:40 --interp",
       "gap 5:40 needs 10 context frames before frame 5, the clip has only 6"},
      {ex + "--gap 100:300 --interp", "no keyframe after the gap"},
      {ex + "--gap 100:101 --interp", "gap 100:101 is empty"},
      {ex + "--gap 20:50 --gap 40:80 --interp", "gaps 20:50 and 40:80 overlap"},
      {ex + "--gap 20:50 --gap 55:80 --interp", "gap 55:80 needs its context frames 46..55"},
      {"--gap 100:300 --interp < " + feat, "no keyframe after the gap"},
      {ex + "--interp", "no gap given"},
      {ex + "--gap 20:50", "no model at /nonexistent/silk-model.safetensors: pass --model FILE"},
      {ex + "--gap 20:50 --model some.silk", "cannot open some.silk"},
      {"--gap 20:50 < " + feat, "no model at /nonexistent/silk-model.safetensors"},
      {ex + "--gap 20:50 --interp --model some.silk", "--interp and --model exclude each other"},
      {ex + "--gap 20:50 --interp --ik arms", "arms"},
      {ex + "--gap 20:50 --interp --output-format xml", "--output-format 'xml'"},
      {ex + "--gap 20:50 --interp --output-format feat -o OUT.bvh", "contradicts"},
      {readme + " --gap 20:50 --interp", "neither a BVH file"},
      {"--gap 20:50 --interp < /dev/null", "the input is empty"},
      {"/nonexistent-silk-file.bvh --gap 20:50 --interp", "/nonexistent-silk-file.bvh"},
      {truncated_feat + " --gap 20:50 --interp", truncated_feat},
      {truncated_bvh + " --gap 20:50 --interp", truncated_bvh},
      {ex + "--gap 20:50 --interp --no-such-option", "no-such-option"},
  };
  int index = 0;
  for (const auto& [arguments, message] : cases) {
    const std::string out = kTmp + "error_" + std::to_string(index++) + ".bvh";
    std::remove(out.c_str());
    std::string line = "silk fill " + arguments;
    const size_t placeholder = line.find("OUT.bvh");
    line =
        placeholder == std::string::npos ? line + " -o " + out : line.replace(placeholder, 7, out);
    const Result r = Bash(line);
    EXPECT_NE(r.exit_code, 0) << line;
    EXPECT_EQ(LineCount(r.err), 1) << line << ": " << r.err;
    EXPECT_EQ(r.err.rfind("silk fill: error: ", 0), 0u) << r.err;
    EXPECT_NE(r.err.find(message), std::string::npos) << line << ": " << r.err;
    EXPECT_TRUE(r.out.empty()) << line;
    EXPECT_FALSE(Exists(out)) << line;
  }
  // A failing run leaves an existing output file as it was.
  const std::string existing = kTmp + "existing.bvh";
  WriteFileAtomically(existing, "old contents\n");
  EXPECT_NE(Bash("silk fill " + ex + "--gap 5:40 --interp -o " + existing).exit_code, 0);
  EXPECT_EQ(ReadWholeFile(existing), "old contents\n");
}

// silk draw on a fill's result: the generated frames in blue, rows for the fill and the
// original at the same frames, from a file or a pipe; bad requests are one line and no file.
TEST(CliFill, DrawShowsTheFilledGapNextToTheOriginal) {
  const std::string filled = kTmp + "draw-filled.bvh", svg = kTmp + "draw.svg";
  std::remove(svg.c_str());
  ASSERT_EQ(Bash("silk fill " + kExample + " --gap 100:130 --interp -o " + filled).exit_code, 0);
  Result r = Bash("silk draw " + filled + " " + kExample + " --gap 100:130 --every 5 -o " + svg);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(r.err.empty()) << r.err;
  const std::string picture = ReadWholeFile(svg);
  // Default range 90..140 (10 frames either side), every 5th frame: 11 figures per row, 22 in all.
  auto count = [&](const std::string& needle) {
    int n = 0;
    for (size_t at = picture.find(needle); at != std::string::npos;
         at = picture.find(needle, at + 1))
      ++n;
    return n;
  };
  EXPECT_EQ(count("<g class=\"pose\""), 22);
  // Frames 105..125 and the keyframes 100 and 130 in both rows, plus one legend line each.
  EXPECT_EQ(count("stroke=\"#1f77b4\" stroke-width"), 2 * 5 + 1);
  EXPECT_EQ(count("stroke=\"#d62728\" stroke-width"), 2 * 2 + 1);
  EXPECT_EQ(count("<line x1="), 22 * 21 + 3);  // 21 bones per LaFAN1 figure, 3 legend lines
  EXPECT_NE(picture.find(">cli_fill_draw-filled.bvh</text>"), std::string::npos);
  EXPECT_NE(picture.find(">example.bvh</text>"), std::string::npos);

  // From a pipe to stdout: the same figures.
  r = Bash("cat " + filled + " | silk draw --gap 100:130 --every 5 --title piped");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find(">piped</text>"), std::string::npos);
  EXPECT_EQ(r.out.find("<svg"), r.out.find("<?xml") + 39);

  for (const std::string& bad :
       {std::string("silk draw ") + kTmp + "missing.bvh -o " + svg + ".2.svg",
        "silk draw " + kExample + " --frames 250:320 -o " + svg + ".2.svg",
        "silk draw " + kExample + " --frames 20:10 -o " + svg + ".2.svg",
        "silk draw " + kExample + " --gap 290:310 -o " + svg + ".2.svg",
        "silk draw " + kExample + " --every 0 -o " + svg + ".2.svg",
        "silk draw " + kExample + " -o " + svg + ".2.pdf"}) {
    r = Bash(bad);
    EXPECT_NE(r.exit_code, 0) << bad;
    EXPECT_EQ(LineCount(r.err), 1) << bad << ": " << r.err;
    EXPECT_FALSE(Exists(svg + ".2.svg")) << bad;
    EXPECT_FALSE(Exists(svg + ".2.pdf")) << bad;
  }
}

TEST(CliFill, HelpDescribesTheGaps) {
  const Result r = Bash("silk fill --help");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("usage: silk fill"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("--gap"), std::string::npos);
  EXPECT_NE(r.out.find("--interp"), std::string::npos);
}

TEST(CliFill, FirstRunSaysItCompilesAndLaterRunsReuseTheCompiledKernels) {
  // A fresh kernel cache for silk and for PoCL: the first fill compiles (one line says so), the
  // second builds every program from the cached binaries and says nothing of it; a damaged cache
  // file is rebuilt from source and replaced, with the same output.
  const std::string cache = kTmp + "kernel-cache", pocl = kTmp + "pocl-cache";
  std::system(("rm -rf '" + cache + "' '" + pocl + "'").c_str());
  // SILK_KERNEL_CACHE_WAIT=1: each run waits for its background writer of the binaries.
  const std::string env =
      "SILK_KERNEL_CACHE='" + cache + "' POCL_CACHE_DIR='" + pocl + "' SILK_KERNEL_CACHE_WAIT=1 ";
  const std::string fill = env + "silk fill " + kExample + " --gap 100:140 -o " + kTmp;
  Result r = Bash(fill + "cold.bvh");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err.rfind("silk: compiling OpenCL kernels for ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find("kept in " + cache + " for later runs)\n"), std::string::npos) << r.err;
  EXPECT_EQ(LineCount(r.err), 2) << r.err;  // that line and the fill's summary
  r = Bash(fill + "warm.bvh");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err.find("compiling"), std::string::npos) << r.err;
  EXPECT_EQ(ReadWholeFile(kTmp + "warm.bvh"), ReadWholeFile(kTmp + "cold.bvh"));
  // Damage every cached binary: the next run compiles again and writes good ones.
  std::system(("for f in '" + cache + "'/*.bin; do printf garbage > \"$f\"; done").c_str());
  r = Bash(fill + "damaged.bvh");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err.rfind("silk: compiling OpenCL kernels for ", 0), 0u) << r.err;
  EXPECT_EQ(ReadWholeFile(kTmp + "damaged.bvh"), ReadWholeFile(kTmp + "cold.bvh"));
  r = Bash(fill + "warm2.bvh");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err.find("compiling"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace silk
