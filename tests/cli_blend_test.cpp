// silk blend end to end: it fits the shipped model's interpolation blend on a LaFAN1 validation
// take, writes a model file silk fill and silk info read, and refuses bad input in one line
// without writing a file.

#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "lib/util/atomic_file.h"
#include "tests/cli_harness.h"
#include "tests/test_util.h"

namespace silk {
namespace {

namespace fs = std::filesystem;

const std::string kModel = std::string(SILK_SOURCE_DIR) + "/models/silk-small-lafan1.safetensors";
const std::string kData = std::string(SILK_SHARED_DATA) + "/lafan1";
const std::string kTake = kData + "/walk4_subject1.bvh";

test::ShellResult RunIn(const fs::path& dir, const std::string& line) {
  return test::RunShell(line, (dir / "stderr.txt").string());
}

TEST(CliBlend, FitsWritesAFileThatFillUsesAndThatTurnsOff) {
  const fs::path dir = test::FreshTestDir("cli_blend");
  const std::string out = (dir / "blended.safetensors").string();
  const test::ShellResult fit =
      RunIn(dir, "$SILK blend --model " + kModel + " --data " + kData +
                   " --validation-takes walk4_subject1 --lengths 3,20 --offset 300 --json -o " +
                   out);
  ASSERT_EQ(fit.exit_code, 0) << fit.err;
  const nlohmann::json j = nlohmann::json::parse(fit.out);
  ASSERT_EQ(j.at("lengths").size(), 2u);
  const nlohmann::json& three = j.at("lengths")[0];
  EXPECT_EQ(three.at("missing"), 3);
  EXPECT_GT(three.at("windows").get<int>(), 10);
  // At 3 frames interpolation is nearly right: the fit keeps a weight, and it helps.
  EXPECT_GT(three.at("weight").get<double>(), 0.2);
  EXPECT_LT(three.at("blended_error").get<double>(), three.at("model_error").get<double>());
  EXPECT_NE(fit.err.find("wrote " + out), std::string::npos) << fit.err;

  const test::ShellResult info = RunIn(dir, "$SILK info " + out + " --json");
  ASSERT_EQ(info.exit_code, 0) << info.err;
  const nlohmann::json blend =
      nlohmann::json::parse(info.out).at("fill_options").at("interpolation_blend");
  EXPECT_EQ(blend.at("missing")[0], 3);
  EXPECT_EQ(blend.at("weight")[0], three.at("weight"));
  // The started-from model by file name: no path of the machine the model was trained on.
  const std::string init_from =
      nlohmann::json::parse(info.out).at("training_options").at("init_from");
  EXPECT_EQ(init_from.find('/'), std::string::npos) << init_from;

  // A 3-frame gap: the blended file fills otherwise than the model alone, and with
  // --interpolation-blend off exactly as it.
  const std::string gap = " --gap 200:204 ";
  auto fill = [&](const std::string& model, const std::string& extra, const std::string& name) {
    const std::string path = (dir / name).string();
    const test::ShellResult r =
        RunIn(dir, "$SILK fill " + kTake + gap + "--model " + model + extra + " -o " + path);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return ReadWholeFile(path);
  };
  const std::string raw = fill(kModel, " --interpolation-blend off", "raw.bvh");
  const std::string blended = fill(out, "", "blended.bvh");
  const std::string off = fill(out, " --interpolation-blend off", "off.bvh");
  EXPECT_NE(blended, raw);
  EXPECT_EQ(off, raw);
  // The summary line says when the blend is used.
  const std::string summary_path = (dir / "summary.bvh").string();
  const test::ShellResult on_line =
      RunIn(dir, "$SILK fill " + kTake + gap + "--model " + out + " -o " + summary_path);
  EXPECT_NE(on_line.err.find("and its interpolation blend (gaps of up to "),
            std::string::npos)
      << on_line.err;
  const test::ShellResult off_line = RunIn(dir, "$SILK fill " + kTake + gap + "--model " + out +
                                                    " --interpolation-blend off -o " + summary_path);
  EXPECT_EQ(off_line.err.find("interpolation blend"), std::string::npos) << off_line.err;
}

TEST(CliBlend, BadInputIsOneLineAndWritesNothing) {
  const fs::path dir = test::FreshTestDir("cli_blend_bad");
  const std::string out = (dir / "never.safetensors").string();
  const test::ShellResult missing = RunIn(
      dir, "$SILK blend --model " + kModel + " --data " + kData +
               " --validation-takes no_such_take -o " + out);
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_EQ(missing.err, "silk blend: error: --validation-takes: no no_such_take.bvh in --data\n");
  const test::ShellResult zero = RunIn(
      dir, "$SILK blend --model " + kModel + " --data " + kData + " --lengths 0,5 -o " + out);
  EXPECT_EQ(zero.exit_code, 1);
  EXPECT_EQ(zero.err, "silk blend: error: --lengths: gap lengths start at 1\n");
  const test::ShellResult blend_option =
      RunIn(dir, "$SILK fill " + kTake + " --gap 200:204 --interpolation-blend maybe -o " + out);
  EXPECT_EQ(blend_option.exit_code, 1);
  EXPECT_NE(blend_option.err.find("--interpolation-blend"), std::string::npos) << blend_option.err;
  // A folder that does not exist fails before the fit.
  const test::ShellResult no_folder = RunIn(
      dir, "$SILK blend --model " + kModel + " --data " + kData + " -o " + dir.string() +
               "/no/such/m.safetensors");
  EXPECT_EQ(no_folder.exit_code, 1);
  EXPECT_NE(no_folder.err.find("no folder"), std::string::npos) << no_folder.err;
  EXPECT_FALSE(fs::exists(out));
}

}  // namespace
}  // namespace silk
