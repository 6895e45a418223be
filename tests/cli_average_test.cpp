// silk average through the executable: the mean of copies of the shipped model is the model,
// and what cannot be averaged is one error line and no output file.

#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "lib/model/model_file.h"
#include "tests/cli_harness.h"
#include "tests/test_util.h"

namespace silk {
namespace {

namespace fs = std::filesystem;

const std::string kModel = std::string(SILK_SOURCE_DIR) + "/models/silk-small-lafan1.safetensors";
const std::string kTinyModel =
    std::string(SILK_SOURCE_DIR) + "/tests/fuzz/corpus/model_file/tiny.safetensors";

test::ShellResult Bash(const fs::path& dir, const std::string& line) {
  return test::RunShell(line, (dir / "stderr.txt").string());
}

TEST(CliAverage, TheMeanOfCopiesOfAModelIsThatModel) {
  const fs::path dir = test::FreshTestDir("cli_average_copies");
  const fs::path out = dir / "mean.safetensors";
  const test::ShellResult r =
      Bash(dir, "\"$SILK\" average " + kModel + " " + kModel + " " + kModel + " -o " + out.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("silk average: 3 models"), std::string::npos) << r.err;
  const ModelFile model = LoadModelFile(kModel), mean = LoadModelFile(out.string());
  ASSERT_EQ(mean.tensors.size(), model.tensors.size());
  for (const auto& [name, tensor] : model.tensors) EXPECT_EQ(mean.tensors.at(name), tensor) << name;
  const int64_t step = model.meta.training_step;
  EXPECT_EQ(mean.meta.training_step, step);
  EXPECT_EQ(mean.meta.training_options.at("averaged_steps"), nlohmann::json({step, step, step}));
}

TEST(CliAverage, WhatCannotBeAveragedIsOneLineAndNoFile) {
  const fs::path dir = test::FreshTestDir("cli_average_bad");
  const fs::path out = dir / "mean.safetensors";
  struct Case {
    std::string args, fragment;
  } cases[] = {
      {kModel + " -o " + out.string(), "at least two model files, got 1"},
      {kModel + " " + kModel, "give the output file with -o"},
      {kModel + " " + kTinyModel + " -o " + out.string(), kTinyModel + ": d_model"},
      {kModel + " " + (dir / "absent.safetensors").string() + " -o " + out.string(),
       "absent.safetensors"},
  };
  for (const Case& c : cases) {
    const test::ShellResult r = Bash(dir, "\"$SILK\" average " + c.args);
    EXPECT_EQ(r.exit_code, 1) << c.args << ": " << r.err;
    EXPECT_EQ(test::StderrLines(r.err), 1) << c.args << ": " << r.err;
    EXPECT_EQ(r.err.rfind("silk average: error: ", 0), 0u) << r.err;
    EXPECT_NE(r.err.find(c.fragment), std::string::npos) << c.args << ": " << r.err;
    EXPECT_FALSE(fs::exists(out)) << c.args;
  }
}

}  // namespace
}  // namespace silk
