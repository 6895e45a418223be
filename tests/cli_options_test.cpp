// The option groups the commands share (cli/options.h) through the executable: -o, --output and
// --out write the same file; -o/--output with --out is one error line in every command that
// writes a file; --device and --preset have one help text in every command that takes them.

#include <gtest/gtest.h>

#include <filesystem>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "lib/util/atomic_file.h"
#include "tests/cli_harness.h"
#include "tests/test_util.h"

namespace silk {
namespace {

namespace fs = std::filesystem;

const std::string kExample = std::string(SILK_SOURCE_DIR) + "/tests/data/example.bvh";
const std::string kModel = std::string(SILK_SOURCE_DIR) + "/models/silk-small-lafan1.safetensors";

test::ShellResult Bash(const fs::path& dir, const std::string& line) {
  return test::RunShell(line, (dir / "stderr.txt").string());
}

TEST(CliOptions, DashOOutputAndOutWriteTheSameFile) {
  const fs::path dir = test::FreshTestDir("cli_options_spellings");
  std::map<std::string, std::string> written;
  for (const std::string spelling : {"-o", "--output", "--out"}) {
    const fs::path out = dir / ("example" + spelling + ".feat");
    const test::ShellResult r =
        Bash(dir, "\"$SILK\" bvh2feat " + kExample + " " + spelling + " " + out.string());
    ASSERT_EQ(r.exit_code, 0) << spelling << ": " << r.err;
    written[spelling] = ReadWholeFile(out.string());
    EXPECT_FALSE(written[spelling].empty()) << spelling;
  }
  EXPECT_EQ(written["--output"], written["-o"]);
  EXPECT_EQ(written["--out"], written["-o"]);
  // A command that had --out before -o/--output: both names still write its file.
  for (const std::string spelling : {"--out", "--output"}) {
    const fs::path out = dir / ("mean" + spelling + ".safetensors");
    const test::ShellResult r = Bash(
        dir, "\"$SILK\" average " + kModel + " " + kModel + " " + spelling + " " + out.string());
    ASSERT_EQ(r.exit_code, 0) << spelling << ": " << r.err;
    EXPECT_TRUE(fs::exists(out)) << spelling;
  }
}

TEST(CliOptions, OutputAndOutTogetherAreOneErrorLineAndNoFile) {
  const fs::path dir = test::FreshTestDir("cli_options_conflict");
  const std::string a = (dir / "a.out").string(), b = (dir / "b.out").string();
  const std::string both = " -o " + a + " --out " + b;
  const std::string long_both = " --output " + a + " --out " + b;
  const std::vector<std::pair<std::string, std::string>> commands = {
      {"average", kModel + " " + kModel + both},
      {"bvh2feat", kExample + both},
      {"draw", kExample + long_both},
      {"feat2bvh", "-" + both + " </dev/null"},
      {"plot", "-" + both + " </dev/null"},
      {"retarget", kExample + " --to " + kExample + both},
      {"train", "--data " + dir.string() + both},
      {"tune", long_both},
  };
  for (const auto& [command, args] : commands) {
    const test::ShellResult r = Bash(dir, "\"$SILK\" " + command + " " + args);
    EXPECT_EQ(r.exit_code, 1) << command << ": " << r.err;
    EXPECT_EQ(test::StderrLines(r.err), 1) << command << ": " << r.err;
    EXPECT_EQ(r.err, "silk " + command + ": error: -o/--output and --out exclude each other\n")
        << command;
    EXPECT_FALSE(fs::exists(a) || fs::exists(b)) << command;
  }
}

// The help text of `option` in `silk COMMAND --help`, its whitespace collapsed (the column of
// the texts depends on the command's longest option).
std::string HelpOf(const fs::path& dir, const std::string& command, const std::string& option) {
  const test::ShellResult r = Bash(dir, "\"$SILK\" " + command + " --help");
  EXPECT_EQ(r.exit_code, 0) << command << ": " << r.err;
  const size_t at = r.out.find("  " + option + " arg");
  if (at == std::string::npos) return "(" + command + " has no " + option + ")";
  size_t end = r.out.find("\n  -", at);
  if (end == std::string::npos) end = r.out.size();
  std::istringstream words(r.out.substr(at, end - at));
  std::string text, word;
  while (words >> word) text += (text.empty() ? "" : " ") + word;
  return text;
}

TEST(CliOptions, DeviceAndPresetHaveOneHelpText) {
  const fs::path dir = test::FreshTestDir("cli_options_help");
  const std::string device = HelpOf(dir, "devices", "--device");
  EXPECT_NE(device.find("OpenCL device"), std::string::npos) << device;
  for (const char* command : {"bench", "train", "tune"})
    EXPECT_EQ(HelpOf(dir, command, "--device"), device) << command;
  const std::string preset = HelpOf(dir, "bench", "--preset");
  EXPECT_NE(preset.find("tiny"), std::string::npos) << preset;
  for (const char* command : {"train", "tune"})
    EXPECT_EQ(HelpOf(dir, command, "--preset"), preset) << command;
}

TEST(CliOptions, AnUnknownPresetNamesTheOption) {
  const fs::path dir = test::FreshTestDir("cli_options_preset");
  for (const std::string& command :
       std::vector<std::string>{"bench", "train --data " + dir.string(), "tune"}) {
    const test::ShellResult r = Bash(dir, "\"$SILK\" " + command + " --preset huge");
    EXPECT_EQ(r.exit_code, 1) << command << ": " << r.err;
    EXPECT_NE(r.err.find(": error: --preset: unknown preset 'huge' (expected tiny, small or "
                         "paper)"),
              std::string::npos)
        << command << ": " << r.err;
  }
}

}  // namespace
}  // namespace silk
