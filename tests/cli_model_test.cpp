// A trained model end to end through the CLI: `silk train` makes a tiny model from two real
// LaFAN1 takes, then `silk fill --model` fills gaps of the example clip through real pipes,
// `silk eval --model` scores it, and a clip of another skeleton is refused.

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "dataio/bvh.h"
#include "lib/util/atomic_file.h"
#include "tests/cli_harness.h"

namespace silk {
namespace {

const std::string kData = SILK_SHARED_DATA;
const std::string kExample = std::string(SILK_SOURCE_DIR) + "/tests/data/example.bvh";
// ctest runs each test in its own process, two at a time: keep their files apart.
const std::string kTmp =
    std::string(SILK_TEST_TMP) + "/cli_model_" + std::to_string(getpid()) + "_";
const std::string kModel = kTmp + "tiny.safetensors";

using Result = test::ShellResult;

Result Bash(const std::string& line) { return test::RunShell(line, kTmp + "stderr.txt"); }

// One tiny model per test binary, trained on first use.
const std::string& TinyModel() {
  static const bool trained = [] {
    std::remove(kModel.c_str());
    std::remove((kModel + ".resume").c_str());
    const Result r = Bash("$SILK train --data " + kData + "/lafan1/walk4_subject1.bvh " + kData +
                          "/lafan1/push1_subject2.bvh --validation-takes \"\" --preset tiny "
                          "--steps 40 --batch 8 --warmup 20 --log-every 20 -o " +
                          kModel);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return r.exit_code == 0;
  }();
  EXPECT_TRUE(trained);
  return kModel;
}

TEST(CliModel, FillThroughPipesChangesOnlyTheGapFrames) {
  const std::string model = TinyModel();
  const Result r =
      Bash("cat " + kExample + " | $SILK fill - --gap 100:130 --gap 200:245 --model " + model);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Motion in = ReadBvhFile(kExample);
  const Motion out = ParseBvh(r.out, "<fill output>");
  ASSERT_EQ(out.frame_count, in.frame_count);
  ASSERT_TRUE(out.skeleton == in.skeleton);
  const int channels = in.skeleton.channel_count();
  int changed_gap_frames = 0;
  for (int f = 0; f < in.frame_count; ++f) {
    const bool in_gap = (f > 100 && f < 130) || (f > 200 && f < 245);
    double diff = 0;
    for (int c = 0; c < channels; ++c)
      diff = std::max(diff, std::fabs(in.frame(f)[c] - out.frame(f)[c]));
    if (in_gap) {
      changed_gap_frames += diff > 1e-3;
    } else {
      EXPECT_LE(diff, 1e-6) << "frame " << f << " outside the gaps changed";
    }
  }
  EXPECT_EQ(changed_gap_frames, 29 + 44);
  EXPECT_NE(r.err.find("filled 2 gaps"), std::string::npos) << r.err;
}

TEST(CliModel, FeatureStreamPipeAndInfo) {
  const std::string model = TinyModel();
  const Result r = Bash("$SILK bvh2feat " + kExample + " | $SILK fill --gap 50:90 --model " +
                        model + " | $SILK feat2bvh | $SILK info - --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json info = nlohmann::json::parse(r.out);
  EXPECT_EQ(info.dump().find("\"frames\":300") != std::string::npos ||
                info.dump().find("\"frame_count\":300") != std::string::npos,
            true)
      << r.out.substr(0, 400);
}

// A clip of another humanoid rig fills through the joint map (docs/retargeting.md); a missing
// model is one error line and no output.
TEST(CliModel, AnotherRigFillsThroughTheMapAndAMissingModelIsOneLine) {
  const std::string model = TinyModel();
  const std::string out = kTmp + "bandai_filled.bvh";
  std::remove(out.c_str());
  const Result r = Bash("$SILK fill " + kData +
                        "/bandai-namco-1/dataset-1_bow_active_001.bvh --gap 20:50 --model " +
                        model + " -o " + out);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("silk fill: mapped 21 of the input's 22 joints"), std::string::npos)
      << r.err;
  EXPECT_TRUE(std::ifstream(out).good());
  std::remove(out.c_str());
  const Result missing = Bash("$SILK fill " + kExample + " --gap 20:50 --model " + kTmp +
                              "no-such-model.safetensors -o " + out);
  EXPECT_NE(missing.exit_code, 0);
  EXPECT_EQ(std::count(missing.err.begin(), missing.err.end(), '\n'), 1) << missing.err;
  EXPECT_FALSE(std::ifstream(out).good());
}

TEST(CliModel, EvalScoresTheModelNextToTheBaselines) {
  const std::string model = TinyModel();
  const Result r =
      Bash("$SILK eval --data " + kData + "/lafan1 --lengths 5 --json --model " + model);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j.at("methods").size(), 4u) << r.out.substr(0, 400);  // ground truth, 2 baselines
  const std::string dump = j.at("methods").dump();
  EXPECT_NE(dump.find("tiny.safetensors"), std::string::npos);
  EXPECT_EQ(j.at("end_correction"), true);
  EXPECT_EQ(j.at("mirror_average"), true);  // auto, and LaFAN1's rig is symmetric
  // The raw single fill scores otherwise, and the table says which it scored.
  const Result raw =
      Bash("$SILK eval --data " + kData +
           "/lafan1 --lengths 5 --end-correction off --mirror-average off --model " + model);
  ASSERT_EQ(raw.exit_code, 0) << raw.err;
  EXPECT_NE(raw.out.find("model output: raw (--end-correction off); one fill (no mirror average)"),
            std::string::npos)
      << raw.out;
  const Result table = Bash("$SILK eval --data " + kData + "/lafan1 --lengths 5 --model " + model);
  ASSERT_EQ(table.exit_code, 0) << table.err;
  EXPECT_NE(table.out.find("model output: end correction on, as silk fill writes it "
                           "(--end-correction off: the raw output); mirror average "
                           "(--mirror-average off: one fill)"),
            std::string::npos)
      << table.out;
  auto model_row = [](const std::string& text) {
    return text.substr(text.find("tiny.safetensors"));
  };
  EXPECT_NE(model_row(raw.out), model_row(table.out));
}

}  // namespace
}  // namespace silk
