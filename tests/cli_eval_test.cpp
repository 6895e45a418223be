// silk eval end to end through bash pipes on LaFAN1-partial (SILK_SHARED_DATA/lafan1).

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "tests/cli_harness.h"

namespace {

const std::string kData = std::string(SILK_SHARED_DATA) + "/lafan1";
const std::string kStderr = std::string(SILK_TEST_TMP) + "/cli_eval_stderr.txt";

using Result = silk::test::ShellResult;

// Runs `silk eval ARGS` through bash; stdout through the pipe, stderr through a file.
Result RunEval(const std::string& arguments) {
  return silk::test::RunShell("$SILK eval " + arguments, kStderr);
}

int LineCount(const std::string& text) {
  int lines = 0;
  for (char c : text) lines += c == '\n';
  return lines;
}

TEST(CliEval, JsonHasTheProtocolAndBothBaselines) {
  const Result r = RunEval("--data " + kData + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);  // throws (fails) if not JSON
  EXPECT_EQ(j.at("protocol"), "lafan1");
  EXPECT_EQ(j.at("test_windows"), 376);
  EXPECT_EQ(j.at("train_files"), 24);
  EXPECT_EQ(j.at("test_files"), 3);
  EXPECT_EQ(j.at("train_subjects"), (std::vector<int>{1, 2, 3, 4}));
  EXPECT_EQ(j.at("test_subjects"), (std::vector<int>{5}));
  EXPECT_EQ(j.at("lengths"), (std::vector<int>{5, 15, 30, 45}));
  EXPECT_GT(j.at("stats_windows").get<int>(), 5000);
  const auto& methods = j.at("methods");
  ASSERT_EQ(methods.size(), 3u);
  EXPECT_EQ(methods[0].at("name"), "ground truth");
  EXPECT_EQ(methods[1].at("name"), "zero-velocity");
  EXPECT_EQ(methods[2].at("name"), "interpolation");
  for (const char* metric : {"l2q", "l2p", "npss"}) {
    ASSERT_EQ(methods[1].at(metric).size(), 4u);
    ASSERT_EQ(methods[2].at(metric).size(), 4u);
    for (int k = 0; k < 4; ++k) {
      const double zero = methods[1].at(metric)[k], interp = methods[2].at(metric)[k];
      EXPECT_GT(interp, 0.0) << metric;
      EXPECT_LT(interp, zero) << metric << " at " << k;
      EXPECT_NEAR(methods[0].at(metric)[k].get<double>(), 0.0, 1e-9) << metric;
    }
  }
  // Foot skate: the ground truth's feet barely move while planted; both baselines
  // slide more.
  EXPECT_EQ(j.at("feet"), (std::vector<std::string>{"LeftFoot", "RightFoot"}));
  for (int k = 0; k < 4; ++k) {
    const double truth = methods[0].at("foot_skate")[k];
    EXPECT_GT(truth, 0.0);
    EXPECT_LT(truth, 1.0);
    EXPECT_GT(methods[1].at("contact_frames")[k].get<long long>(), 500);
    EXPECT_GT(methods[2].at("foot_skate")[k].get<double>(), truth) << k;
  }
  EXPECT_EQ(j.at("forward_axis"), "+Y");
  // The forward axis detected from the skeleton (dataio/features.h) is LaFAN1's +Y, so the
  // numbers are the same.
  const Result detected = RunEval("--data " + kData + " --json --forward auto");
  ASSERT_EQ(detected.exit_code, 0) << detected.err;
  const nlohmann::json d = nlohmann::json::parse(detected.out);
  EXPECT_EQ(d.at("forward_axis"), "+Y");
  EXPECT_EQ(d.at("methods"), methods);
  // Progress and summary go to stderr only.
  EXPECT_NE(r.err.find("silk eval: 24 train + 3 test files loaded"), std::string::npos) << r.err;
}

TEST(CliEval, TableHasOneRowPerMethodAndMatchesJson) {
  const Result table = RunEval("--data " + kData + " --lengths 15");
  ASSERT_EQ(table.exit_code, 0) << table.err;
  EXPECT_NE(table.out.find("376 test windows"), std::string::npos) << table.out;
  std::istringstream lines(table.out);
  std::string line, interp_line;
  int method_rows = 0;
  while (std::getline(lines, line)) {
    if (line.rfind("zero-velocity", 0) == 0 || line.rfind("ground truth", 0) == 0) ++method_rows;
    if (line.rfind("interpolation", 0) == 0) {
      ++method_rows;
      interp_line = line;
    }
  }
  EXPECT_EQ(method_rows, 3);
  const Result json = RunEval("--data " + kData + " --lengths 15 --json");
  ASSERT_EQ(json.exit_code, 0) << json.err;
  const nlohmann::json j = nlohmann::json::parse(json.out);
  char expected[64];
  std::snprintf(expected, sizeof expected, "%9.4f", j["methods"][2]["l2p"][0].get<double>());
  EXPECT_NE(interp_line.find(expected), std::string::npos) << interp_line << " vs " << expected;
}

TEST(CliEval, BadArgumentsGiveOneErrorLine) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"", "'--data' is required"},
      {"--data " + kData + " --lengths 5,0", "--lengths"},
      {"--data " + kData + " --lengths 5,x", "--lengths"},
      {"--data " + kData + " --train 1-x", "subject list"},
      {"--data " + kData + " --train 1-5", "both train and test"},
      {"--data " + kData + " --model some.silk", "cannot open some.silk"},
      {"--data " + kData + " --forward W", "forward axis"},
      {"--data /nonexistent-silk-folder", "/nonexistent-silk-folder"},
      {"--data " + std::string(SILK_SOURCE_DIR) + "/docs", "no *.bvh file"},
      {"--data " + kData + " --no-such-option", "no-such-option"},
  };
  for (const auto& [arguments, message] : cases) {
    const Result r = RunEval(arguments);
    EXPECT_NE(r.exit_code, 0) << arguments;
    EXPECT_EQ(LineCount(r.err), 1) << arguments << ": " << r.err;
    EXPECT_EQ(r.err.rfind("silk eval: error: ", 0), 0u) << r.err;
    EXPECT_NE(r.err.find(message), std::string::npos) << arguments << ": " << r.err;
    EXPECT_TRUE(r.out.empty()) << arguments << ": " << r.out;
  }
}

TEST(CliEval, HelpExitsZero) {
  const Result r = RunEval("--help");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("usage: silk eval"), std::string::npos);
  EXPECT_NE(r.out.find("--lengths"), std::string::npos);
}

}  // namespace
