// The ablation switches of `silk train` end to end: each switch trains a tiny model
// on two real LaFAN1 takes (finite loss, the switch recorded in the model file), and
// `silk fill --model` honours it on the example clip through a pipe (only the gap frames change).

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>

#include "dataio/bvh.h"
#include "lib/model/model_file.h"
#include "lib/render/svg_plot.h"
#include "lib/util/atomic_file.h"
#include "tests/cli_harness.h"

namespace silk {
namespace {

const std::string kData = SILK_SHARED_DATA;
const std::string kExample = std::string(SILK_SOURCE_DIR) + "/tests/data/example.bvh";
const std::string kTmp =
    std::string(SILK_TEST_TMP) + "/cli_ablation_" + std::to_string(getpid()) + "_";

using Result = test::ShellResult;

Result Bash(const std::string& line) { return test::RunShell(line, kTmp + "stderr.txt"); }

// Trains a tiny model with the extra `switches`; returns its path (empty on failure).
std::string TrainTiny(const std::string& name, const std::string& switches) {
  const std::string model = kTmp + name + ".safetensors";
  for (const char* suffix : {"", ".resume", ".log.csv"}) std::remove((model + suffix).c_str());
  const Result r = Bash("$SILK train --data " + kData + "/lafan1/walk4_subject1.bvh " + kData +
                        "/lafan1/push1_subject2.bvh --validation-takes \"\" --preset tiny "
                        "--steps 20 --batch 8 --warmup 10 --log-every 10 " +
                        switches + " -o " + model);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  if (r.exit_code != 0) return "";
  const CsvTable log = ReadCsvTable(model + ".log.csv");
  const int loss = log.ColumnIndex("loss");
  EXPECT_GE(loss, 0);
  EXPECT_FALSE(log.rows.empty());
  for (const auto& row : log.rows) {
    EXPECT_TRUE(std::isfinite(row[loss])) << name;
    EXPECT_GT(row[loss], 0.0) << name;
  }
  return model;
}

// Fills two gaps of the example clip through a pipe: only the gap frames change.
void ExpectFillChangesOnlyTheGaps(const std::string& model) {
  const Result r =
      Bash("cat " + kExample + " | $SILK fill - --gap 100:130 --gap 200:212 --model " + model);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Motion in = ReadBvhFile(kExample);
  const Motion out = ParseBvh(r.out, "<fill output>");
  ASSERT_EQ(out.frame_count, in.frame_count);
  const int channels = in.skeleton.channel_count();
  int changed_gap_frames = 0;
  for (int f = 0; f < in.frame_count; ++f) {
    const bool in_gap = (f > 100 && f < 130) || (f > 200 && f < 212);
    double diff = 0;
    for (int c = 0; c < channels; ++c) {
      ASSERT_TRUE(std::isfinite(out.frame(f)[c])) << f;
      diff = std::max(diff, std::fabs(in.frame(f)[c] - out.frame(f)[c]));
    }
    if (in_gap) {
      changed_gap_frames += diff > 1e-3;
    } else {
      EXPECT_LE(diff, 1e-6) << "frame " << f << " outside the gaps changed";
    }
  }
  EXPECT_EQ(changed_gap_frames, 29 + 11);
}

TEST(CliAblation, FillSlerp) {
  const std::string model = TrainTiny("slerp", "--fill slerp");
  ASSERT_FALSE(model.empty());
  const ModelFile file = LoadModelFile(model);
  EXPECT_EQ(file.meta.feature_layout.at("fill"), "slerp");
  EXPECT_EQ(file.meta.config.d_in, 404);
  EXPECT_EQ(file.meta.config.d_out, 202);
  ExpectFillChangesOnlyTheGaps(model);
}

TEST(CliAblation, VelocityFull) {
  const std::string model = TrainTiny("velocity_full", "--velocity full");
  ASSERT_FALSE(model.empty());
  const ModelFile file = LoadModelFile(model);
  EXPECT_EQ(file.meta.feature_layout.at("velocity"), "full");
  EXPECT_EQ(file.meta.config.d_in, 404);
  EXPECT_EQ(file.meta.config.d_out, 404);
  EXPECT_EQ(file.tensors.at("out.weight").shape, (std::vector<int64_t>{404, 64}));
  EXPECT_EQ(file.tensors.at(kNormOutputStd).shape, (std::vector<int64_t>{404}));
  ExpectFillChangesOnlyTheGaps(model);
}

TEST(CliAblation, KeyframePositionEmbeddingAlsoInEval) {
  const std::string model = TrainTiny("keypos", "--keypos");
  ASSERT_FALSE(model.empty());
  const ModelFile file = LoadModelFile(model);
  EXPECT_EQ(file.meta.feature_layout.at("keypos"), true);
  EXPECT_EQ(file.tensors.at("keypos.l1.weight").shape, (std::vector<int64_t>{64, 2}));
  EXPECT_EQ(file.tensors.at("keypos.l2.weight").shape, (std::vector<int64_t>{64, 64}));
  EXPECT_EQ(file.tensors.count("keypos.act.weight"), 1u);
  ExpectFillChangesOnlyTheGaps(model);
  const Result r =
      Bash("$SILK eval --data " + kData + "/lafan1 --lengths 5 --json --model " + model);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j.at("methods").size(), 4u) << r.out.substr(0, 400);  // ground truth, 2 baselines
  EXPECT_NE(j.at("methods").dump().find("keypos.safetensors"), std::string::npos);
}

TEST(CliAblation, LocalPoseSpace) {
  const std::string model = TrainTiny("local", "--pose-space local");
  ASSERT_FALSE(model.empty());
  const ModelFile file = LoadModelFile(model);
  EXPECT_EQ(file.meta.feature_layout.at("pose_space"), "local");
  ExpectFillChangesOnlyTheGaps(model);
}

TEST(CliAblation, ShippedModelStillLoadsAsDefaults) {
  // The shipped model was trained with every ablation switch at its default.
  const ModelFile file =
      LoadModelFile(std::string(SILK_SOURCE_DIR) + "/models/silk-small-lafan1.safetensors");
  EXPECT_EQ(file.meta.feature_layout.value("keypos", false), false);
  EXPECT_EQ(file.meta.feature_layout.value("fill", std::string("zeros")), "zeros");
  EXPECT_EQ(file.meta.feature_layout.value("velocity", std::string("input")), "input");
  for (const auto& [name, tensor] : file.tensors) EXPECT_NE(name.rfind("keypos.", 0), 0u) << name;
}

}  // namespace
}  // namespace silk
