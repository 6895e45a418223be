// Reliability (docs/reliability.md) end to end through the silk executable: every bad input
// ends in one error line, a non-zero exit, no crash and no output file; signals leave no
// temporaries; outputs that are FIFOs, devices or symlinks stay what they are; two trainings of
// one output do not run at once. Run with SILK_UNDER_TEST=/path/to/an/older/silk to see them
// fail there.

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

#include "dataio/bvh.h"
#include "dataio/feature_stream.h"
#include "dataio/features.h"
#include "lib/model/model_file.h"
#include "lib/util/atomic_file.h"
#include "tests/cli_harness.h"
#include "tests/test_util.h"

namespace silk {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

const std::string kExample = std::string(SILK_SOURCE_DIR) + "/tests/data/example.bvh";
const std::string kModel = std::string(SILK_SOURCE_DIR) + "/models/silk-small-lafan1.safetensors";
const fs::path kTmp = fs::path(SILK_TEST_TMP) / "cli_reliability";

using Result = test::ShellResult;

Result Bash(const std::string& line) {
  fs::create_directories(kTmp);
  return test::RunShell(line, (kTmp / "stderr.txt").string());
}

fs::path Fresh(const std::string& name) { return test::FreshTestDir("cli_reliability/" + name); }

// One error line "silk CMD: error: ... FRAGMENT ...", exit 1, and `output` absent.
void ExpectCleanFailure(const Result& r, const std::string& fragment, const fs::path& output) {
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_EQ(test::StderrLines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find(": error: "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(fragment), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(output)) << output;
}

void ExpectNoTemporaries(const fs::path& dir) {
  for (const auto& entry : fs::recursive_directory_iterator(dir))
    EXPECT_NE(entry.path().extension(), ".tmp") << entry.path();
}

// A stream's bytes with `header` as its JSON header (no writer checks) and `frames` bytes.
std::string StreamBytes(const json& header, const std::string& frames) {
  const std::string text = header.dump();
  std::string bytes(kFeatureStreamMagic, 8);
  for (uint32_t v : {kFeatureStreamVersion, static_cast<uint32_t>(text.size())})
    for (int i = 0; i < 4; ++i) bytes.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
  return bytes + text + frames;
}

// The example clip as a feature stream: its header JSON and its frame bytes.
std::pair<json, std::string> ExampleStream() {
  const Motion motion = ReadBvhFile(kExample);
  FeatureClip clip;
  clip.header.skeleton = motion.skeleton;
  clip.header.frame_time = motion.frame_time;
  clip.header.rig = DetectFeatureRig(motion);
  clip.poses = PosesOf(motion, clip.header.rig);
  const std::string bytes = FormatFeatureStream(clip);
  const uint32_t length =
      static_cast<unsigned char>(bytes[12]) | static_cast<unsigned char>(bytes[13]) << 8 |
      static_cast<unsigned char>(bytes[14]) << 16 | static_cast<unsigned char>(bytes[15]) << 24;
  return {json::parse(bytes.substr(16, length)), bytes.substr(16 + length)};
}

TEST(CliReliability, Feat2bvhOnAHundredThousandJointChainFailsCleanly) {
  const fs::path dir = Fresh("deep");
  json header = ExampleStream().first;
  json joints = json::array();
  for (int j = 0; j < 100000; ++j) {
    joints.push_back({{"name", "j" + std::to_string(j)},
                      {"parent", j - 1},
                      {"offset", {0, 1, 0}},
                      {"channels", {"Xrotation"}},
                      {"end_site", nullptr}});
  }
  header["skeleton"]["joints"] = joints;
  header["rig"] = {{"pelvis", 0}, {"pelvis_name", "j0"}, {"forward_axis", "+Z"}};
  header["frame_count"] = 1;
  header["layout"]["joints"] = 100000;
  const int pose_size = PoseSize(100000);
  header["layout"]["pose_size"] = pose_size;
  header["layout"]["parts"][2]["size"] = 3 * 100000;
  header["layout"]["parts"][3]["offset"] = PoseRotationOffset(100000);
  header["layout"]["parts"][3]["size"] = 6 * 100000;
  WriteFileAtomically((dir / "deep.feat").string(),
                      StreamBytes(header, std::string(4 * static_cast<size_t>(pose_size), '\0')));
  // Before the fix: SIGSEGV, a stack overflow in the recursive BVH writer.
  ExpectCleanFailure(Bash("\"$SILK\" feat2bvh " + (dir / "deep.feat").string() + " -o " +
                          (dir / "deep.bvh").string()),
                     "joint 513 'j513': the hierarchy is deeper than 512 joints", dir / "deep.bvh");
}

TEST(CliReliability, StreamSkeletonsTheBvhReaderRefusesAreRefused) {
  const fs::path dir = Fresh("skeleton");
  const auto [header, frames] = ExampleStream();
  struct Case {
    const char* name;
    std::function<void(json&)> edit;
    const char* message;
  };
  const std::vector<Case> cases = {
      {"duplicate", [](json& j) { j["skeleton"]["joints"][2]["name"] = "LeftUpLeg"; },
       "joint 2 'LeftUpLeg': the name is used twice"},
      {"empty", [](json& j) { j["skeleton"]["joints"][3]["name"] = ""; }, "the name is empty"},
      {"newline", [](json& j) { j["skeleton"]["joints"][3]["name"] = "Left\nFoot"; },
       "joint 3 'Left\\nFoot': the name contains a newline"},
      {"brace", [](json& j) { j["skeleton"]["joints"][3]["name"] = "LeftFoot {"; }, "ends in '{'"},
      {"seven",
       [](json& j) {
         j["skeleton"]["joints"][1]["channels"] = {"Xrotation", "Yrotation", "Zrotation",
                                                   "Xposition", "Yposition", "Zposition",
                                                   "Xrotation"};
       },
       "has 7 channels (at most 6)"},
      {"repeated",
       [](json& j) {
         j["skeleton"]["joints"][1]["channels"] = {"Zrotation", "Zrotation", "Xrotation"};
       },
       "lists a channel twice"}};
  for (const Case& c : cases) {
    json edited = header;
    c.edit(edited);
    const fs::path in = dir / (std::string(c.name) + ".feat");
    WriteFileAtomically(in.string(), StreamBytes(edited, frames));
    const fs::path out = dir / (std::string(c.name) + ".bvh");
    // Before the fix: exit 0 and a BVH that silk info refuses.
    ExpectCleanFailure(Bash("\"$SILK\" feat2bvh " + in.string() + " -o " + out.string()), c.message,
                       out);
    ExpectCleanFailure(
        Bash("\"$SILK\" fill " + in.string() + " --gap 100:130 --interp -o " + out.string()),
        c.message, out);
  }
}

TEST(CliReliability, ValuesBeyondFloat32AreRefusedAtTheSource) {
  const fs::path dir = Fresh("float32");
  std::string text = ReadWholeFile(kExample);
  const size_t motion = text.find("Frame Time:");
  const size_t line_start = text.find('\n', motion) + 1;
  text.replace(line_start, text.find(' ', line_start) - line_start, "1e39");
  WriteFileAtomically((dir / "big.bvh").string(), text);
  // Before the fix: exit 0 and a stream holding inf, which silk then refuses.
  ExpectCleanFailure(Bash("\"$SILK\" bvh2feat " + (dir / "big.bvh").string() + " -o " +
                          (dir / "big.feat").string()),
                     "big.bvh:135: motion value '1e39' is beyond the float32 range",
                     dir / "big.feat");
  // A model whose output bias is 3e38 (finite in float32; its outputs are not).
  ModelFile model = LoadModelFile(kModel);
  for (float& b : model.tensors.at("out.bias").data) b = 3e38f;
  SaveModelFile((dir / "huge.safetensors").string(), model);
  ExpectCleanFailure(
      Bash("\"$SILK\" fill " + kExample + " --gap 100:130 --model " +
           (dir / "huge.safetensors").string() + " -o " + (dir / "huge.feat").string()),
      "beyond float32", dir / "huge.feat");
}

TEST(CliReliability, OutputsThatAreNotRegularFilesStayWhatTheyAre) {
  const fs::path dir = Fresh("special");
  // A FIFO: written in place (a reader gets the whole stream).
  const fs::path fifo = dir / "out.fifo";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0644), 0);
  Result r = Bash("timeout 30 cat " + fifo.string() + " > " + (dir / "copy.bvh").string() +
                  " & \"$SILK\" " + "fill " + kExample +
                  " --gap 100:130 --interp --output-format bvh -o " + fifo.string() + "; wait");
  EXPECT_EQ(r.exit_code, 0) << r.err;
  struct stat st;
  ASSERT_EQ(::lstat(fifo.c_str(), &st), 0);
  EXPECT_TRUE(S_ISFIFO(st.st_mode));
  EXPECT_EQ(ReadBvhFile((dir / "copy.bvh").string()).frame_count, 300);
  // A symlink stays a symlink; its target gets the output.
  fs::create_symlink("target.bvh", dir / "link.bvh");
  r = Bash("\"$SILK\" fill " + kExample + " --gap 100:130 --interp -o " +
           (dir / "link.bvh").string());
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(fs::is_symlink(dir / "link.bvh"));
  EXPECT_EQ(ReadBvhFile((dir / "target.bvh").string()).frame_count, 300);
  // A /dev/full-like character device: ENOSPC reported, the node kept.
  const fs::path full = dir / "full";
  if (::mknod(full.c_str(), S_IFCHR | 0666, makedev(1, 7)) != 0) GTEST_SKIP() << "no mknod";
  r = Bash("\"$SILK\" bvh2feat " + kExample + " -o " + full.string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(test::StderrLines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("No space left on device"), std::string::npos) << r.err;
  ASSERT_EQ(::stat(full.c_str(), &st), 0);
  EXPECT_TRUE(S_ISCHR(st.st_mode));
  ExpectNoTemporaries(dir);
}

// A long stream (the example clip 40 times) so that writing its BVH takes a while.
fs::path LongStream(const fs::path& dir) {
  const auto [header, frames] = ExampleStream();
  json h = header;
  std::string all;
  for (int i = 0; i < 40; ++i) all += frames;
  h["frame_count"] = 40 * header["frame_count"].get<int>();
  const fs::path path = dir / "long.feat";
  WriteFileAtomically(path.string(), StreamBytes(h, all));
  return path;
}

TEST(CliReliability, SignalsDuringTheWriteLeaveNoTemporary) {
  const fs::path dir = Fresh("signal");
  const fs::path in = LongStream(dir);
  const fs::path out = dir / "out.bvh";
  int landed = 0;
  for (int attempt = 0; attempt < 6 && landed < 3; ++attempt) {
    const int signal_number = attempt % 2 ? SIGINT : SIGTERM;
    fs::remove(out);
    const pid_t pid = test::SpawnSilk({"feat2bvh", in.string(), "-o", out.string()},
                                      (dir / "stdout").string(), (dir / "stderr").string());
    ASSERT_GT(pid, 0);
    // Wait until the temporary exists, then signal: the signal lands in the write.
    bool seen = false;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (!seen && std::chrono::steady_clock::now() < deadline) {
      for (const auto& entry : fs::directory_iterator(dir))
        seen = seen || entry.path().extension() == ".tmp";
      if (!seen) std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
    ::kill(pid, signal_number);
    const int code = test::WaitExitCode(pid);
    ExpectNoTemporaries(dir);
    if (code == 0) continue;  // the rename came first: nothing to clean
    ++landed;
    EXPECT_EQ(code, 128 + signal_number);
    EXPECT_FALSE(fs::exists(out));
    const std::string err = ReadWholeFile((dir / "stderr").string());
    EXPECT_EQ(test::StderrLines(err), 1) << err;
    EXPECT_NE(err.find("silk feat2bvh: error: interrupted by SIG"), std::string::npos) << err;
  }
  EXPECT_GT(landed, 0) << "no signal landed inside the write";
}

// The pid of a process that has exited.
pid_t DeadPid() {
  const pid_t child = ::fork();
  if (child == 0) ::_exit(0);
  test::WaitExitCode(child);
  return child;
}

const std::vector<std::string> kTinyTraining = {
    "train", "--data",  kExample, "--preset", "tiny", "--batch",
    "4",     "--steps", "1",      "--warmup", "1",    "--validation-windows",
    "0"};

TEST(CliReliability, SigintBeforeTheTrainingLoopSaysSoAndStaleTemporariesAreSwept) {
  const fs::path dir = Fresh("train_signal");
  const fs::path model = dir / "m.safetensors";
  // What a kill -9 during a checkpoint of an earlier run left.
  const fs::path stale =
      dir / ("m.safetensors.resume." + std::to_string(DeadPid()) + ".Ab12Cd.tmp");
  std::ofstream(stale) << "partial";
  std::vector<std::string> args = kTinyTraining;
  args.insert(args.end(), {"-o", model.string()});
  const pid_t pid = test::SpawnSilk(args, (dir / "stdout").string(), (dir / "stderr").string());
  ASSERT_GT(pid, 0);
  // The sweep runs first thing (after taking the lock); data loading and the OpenCL start-up
  // that follow take much longer, so the signal lands before the training loop.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (fs::exists(stale) && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  EXPECT_FALSE(fs::exists(stale)) << "the stale temporary was not swept";
  ::kill(pid, SIGINT);
  const int code = test::WaitExitCode(pid);
  const std::string err = ReadWholeFile((dir / "stderr").string());
  // Before the fix: killed by SIGINT without a word.
  EXPECT_EQ(code, 130) << err;
  EXPECT_EQ(test::StderrLines(err), 1) << err;
  EXPECT_NE(err.find("silk train: error: interrupted by SIGINT"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(model.string() + ".lock"));
  ExpectNoTemporaries(dir);
}

TEST(CliReliability, TwoTrainingsOfOneOutputDoNotRunAtOnce) {
  const fs::path dir = Fresh("train_lock");
  const fs::path model = dir / "m.safetensors";
  const OutputLock held(model.string());  // as a first `silk train -o m.safetensors` holds it
  std::vector<std::string> args = kTinyTraining;
  args.insert(args.end(), {"-o", model.string()});
  std::string line = "\"$SILK\"";
  for (const std::string& a : args) line += " " + a;
  // Before the fix: the second run trains too.
  ExpectCleanFailure(Bash(line), "is being written by another process", model);
  EXPECT_FALSE(fs::exists(model.string() + ".resume"));
  EXPECT_FALSE(fs::exists(model.string() + ".log.csv"));
}

TEST(CliReliability, ErrorLinesEscapeNewlinesInUserText) {
  const fs::path dir = Fresh("newline");
  const fs::path feat = dir / "example.feat";
  ASSERT_EQ(Bash("\"$SILK\" bvh2feat " + kExample + " -o " + feat.string()).exit_code, 0);
  Result r = Bash("\"$SILK\" feat2bvh " + feat.string() +
                  " --ik-chains \"$(printf \"Left\\nUpLeg,B,C\")\" -o " + (dir / "x.bvh").string());
  ExpectCleanFailure(r, "Left\\nUpLeg", dir / "x.bvh");
  r = Bash("\"$SILK\" bvh2feat " + kExample + " --forward \"$(printf \"+\\nX\")\" -o " +
           (dir / "y.feat").string());
  ExpectCleanFailure(r, "'+\\nX'", dir / "y.feat");
}

TEST(CliReliability, ModelWithImplausibleLayerCountFailsBeforeAllocating) {
  const fs::path dir = Fresh("layers");
  ModelFile model = LoadModelFile(kModel);
  model.meta.config.layers = 1000000;
  SaveModelFile((dir / "liar.safetensors").string(), model);  // valid checksums
  const auto start = std::chrono::steady_clock::now();
  // Before the fix: 5 GB allocated, then std::bad_alloc.
  ExpectCleanFailure(
      Bash("\"$SILK\" fill " + kExample + " --gap 100:130 --model " +
           (dir / "liar.safetensors").string() + " -o " + (dir / "out.bvh").string()),
      "metadata 'layers' = 1000000 does not match the layers", dir / "out.bvh");
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(20));
}

TEST(CliReliability, InvalidUtf8NameErrorNamesTheFileAndTheJoint) {
  const fs::path dir = Fresh("utf8");
  std::string text = ReadWholeFile(kExample);
  text.replace(text.find("JOINT LeftLeg"), 13, "JOINT Left\xFFLeg");
  const fs::path in = dir / "latin1.bvh";
  WriteFileAtomically(in.string(), text);
  ExpectCleanFailure(Bash("\"$SILK\" bvh2feat " + in.string() + " -o " + (dir / "o.feat").string()),
                     in.string() + ": joint 2 name 'Left\\xFFLeg' is not valid UTF-8",
                     dir / "o.feat");
}

}  // namespace
}  // namespace silk
