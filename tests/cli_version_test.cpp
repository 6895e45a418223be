// `silk --version` and what `silk info` says about the silk that wrote a model file.

#include <gtest/gtest.h>
#include <unistd.h>

#include <nlohmann/json.hpp>
#include <regex>
#include <string>

#include "lib/model/model_file.h"
#include "lib/util/build_info.h"
#include "tests/cli_harness.h"
#include "tests/test_util.h"

namespace silk {
namespace {

using Result = test::ShellResult;
const std::string kTmp =
    std::string(SILK_TEST_TMP) + "/cli_version_" + std::to_string(getpid()) + "_";

Result Bash(const std::string& line) { return test::RunShell(line, kTmp + "stderr.txt"); }

TEST(CliVersion, VersionPrintsTheVersionAndTheCommit) {
  // The version is this build's; the commit is that of silk's own last link, which may be older
  // than this test program's (a commit relinks neither, docs/building.md "Version").
  const std::regex expected("silk " + std::regex_replace(SilkVersion(), std::regex("[.]"), "[.]") +
                            " [(]commit ([0-9a-f]{12}(-dirty)?|unknown)[)]\n");
  for (const char* flag : {"--version", "version"}) {
    const Result r = Bash(std::string("$SILK ") + flag);
    EXPECT_EQ(r.exit_code, 0) << flag << r.err;
    EXPECT_TRUE(std::regex_match(r.out, expected)) << flag << ": " << r.out;
  }
}

ModelFile SmallModel() {
  ModelFile model;
  model.meta.config = test::SmallModelSizes();
  model.meta.skeleton = {{"joints", nlohmann::json::array({{{"name", "Hips"}, {"parent", -1}}})}};
  model.tensors[kNormInputMean] = HostTensor({3}, {1.f, 2.f, 3.f});
  model.tensors[kNormInputStd] = HostTensor({3}, {1.f, 1.f, 0.5f});
  model.tensors[kNormOutputMean] = HostTensor({2}, {0.f, -1.f});
  model.tensors[kNormOutputStd] = HostTensor({2}, {2.f, 3.f});
  return model;
}

TEST(CliVersion, InfoShowsTheSilkThatWroteAModel) {
  const std::string path = kTmp + "new.safetensors";
  SaveModelFile(path, SmallModel());
  const Result text = Bash("$SILK info " + path);
  ASSERT_EQ(text.exit_code, 0) << text.err;
  EXPECT_NE(text.out.find("\n  written by silk " + SilkVersionString() + "\n"), std::string::npos)
      << text.out;
  const Result js = Bash("$SILK info --json " + path);
  ASSERT_EQ(js.exit_code, 0) << js.err;
  const nlohmann::json j = nlohmann::json::parse(js.out);
  EXPECT_EQ(j.at("silk_version"), SilkVersion());
  EXPECT_EQ(j.at("silk_commit"), SilkGitCommit());
}

TEST(CliVersion, InfoOnAModelFromBeforeTheVersionSaysSo) {
  const std::string path = kTmp + "old.safetensors";
  SaveModelFile(path, SmallModel());
  TensorFile old = LoadTensorFile(path, kModelFormat, kModelFormatVersion);
  old.metadata.erase("silk_version");
  old.metadata.erase("silk_commit");
  SaveTensorFile(path, old);
  const Result text = Bash("$SILK info " + path);
  ASSERT_EQ(text.exit_code, 0) << text.err;
  EXPECT_NE(text.out.find("\n  written by a silk that did not record its version\n"),
            std::string::npos)
      << text.out;
  const nlohmann::json j = nlohmann::json::parse(Bash("$SILK info --json " + path).out);
  EXPECT_TRUE(j.at("silk_version").is_null());
  EXPECT_TRUE(j.at("silk_commit").is_null());
}

}  // namespace
}  // namespace silk
