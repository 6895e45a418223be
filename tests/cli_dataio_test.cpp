// silk bvh2feat / feat2bvh / info end to end through real shell pipes, and bad input: one
// error line on stderr, a non-zero exit, no output file.

#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "dataio/bvh.h"
#include "dataio/fk.h"
#include "lib/util/atomic_file.h"
#include "tests/cli_harness.h"

namespace silk {
namespace {

namespace fs = std::filesystem;

const std::string kSilk = test::SilkExecutable();  // $SILK_UNDER_TEST or this build's
const fs::path kTmp = fs::path(SILK_TEST_TMP) / "cli_dataio";
const fs::path kData = SILK_SHARED_DATA;

struct Result {
  int exit_code = -1;
  std::string out;
  std::string err;
};

std::string Slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// Runs `command` with bash; stdout and stderr are captured in files.
Result Shell(const std::string& command) {
  fs::create_directories(kTmp);
  const fs::path out = kTmp / "stdout.txt";
  const fs::path err = kTmp / "stderr.txt";
  const std::string full =
      "bash -c 'set -o pipefail; " + command + "' >" + out.string() + " 2>" + err.string();
  Result r;
  int status = std::system(full.c_str());
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = Slurp(out);
  r.err = Slurp(err);
  return r;
}

double MaxPositionError(const Motion& a, const Motion& b) {
  EXPECT_EQ(a.frame_count, b.frame_count);
  double worst = 0;
  for (int f = 0; f < std::min(a.frame_count, b.frame_count); ++f) {
    GlobalPose ga = GlobalPoseOf(a, f), gb = GlobalPoseOf(b, f);
    for (size_t j = 0; j < ga.position.size(); ++j) {
      worst = std::max(worst, (ga.position[j] - gb.position[j]).norm());
    }
  }
  return worst;
}

class CliDataio : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!fs::exists(kData / "lafan1-excerpts")) GTEST_SKIP() << "no real data";
    fs::create_directories(kTmp);
  }
};

TEST_F(CliDataio, RoundTripThroughPipes) {
  const std::vector<fs::path> files = {kData / "lafan1-excerpts" / "aiming1_subject1_walk.bvh",
                                       kData / "bandai-namco-1" / "dataset-1_bow_active_001.bvh"};
  for (const fs::path& in : files) {
    if (!fs::exists(in)) continue;
    const fs::path out = kTmp / ("piped_" + in.filename().string());
    Result r =
        Shell(kSilk + " bvh2feat " + in.string() + " | " + kSilk + " feat2bvh > " + out.string());
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_EQ(r.err, "");
    double e = MaxPositionError(ReadBvhFile(in.string()), ReadBvhFile(out.string()));
    std::printf("[ cli pipe ] %s: worst joint position error %.3g cm\n", in.filename().c_str(), e);
    EXPECT_LT(e, 1e-3);
  }
}

TEST_F(CliDataio, StdinStdoutFilesAndIkOptions) {
  const fs::path in = kData / "lafan1-excerpts" / "aiming1_subject1_walk.bvh";
  const fs::path feat = kTmp / "a.feat";
  const fs::path bvh = kTmp / "a.bvh";
  fs::remove(feat);
  Result r = Shell(kSilk + " bvh2feat - -o " + feat.string() + " < " + in.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const std::string ik :
       {"--ik none", "--ik limbs",
        "--ik-chains \"LeftUpLeg,LeftLeg,LeftFoot;RightArm,RightForeArm,RightHand\""}) {
    fs::remove(bvh);
    r = Shell("cat " + feat.string() + " | " + kSilk + " feat2bvh - " + ik + " -o " + bvh.string());
    ASSERT_EQ(r.exit_code, 0) << ik << ": " << r.err;
    EXPECT_LT(MaxPositionError(ReadBvhFile(in.string()), ReadBvhFile(bvh.string())), 1e-3) << ik;
  }
  r = Shell(kSilk + " feat2bvh " + feat.string() + " --ik arms -o " + bvh.string() + ".x");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(test::StderrLines(r.err), 1) << r.err;
  EXPECT_FALSE(fs::exists(bvh.string() + ".x"));
}

TEST_F(CliDataio, InfoOnBvhAndFeatureStream) {
  const fs::path in = kData / "lafan1-excerpts" / "aiming1_subject1_walk.bvh";
  Result r = Shell(kSilk + " info " + in.string() + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  nlohmann::json bvh = nlohmann::json::parse(r.out);
  const Motion m = ReadBvhFile(in.string());
  EXPECT_EQ(bvh["format"], "BVH");
  EXPECT_EQ(bvh["frames"], m.frame_count);
  EXPECT_EQ(bvh["joints"].size(), 22u);
  EXPECT_EQ(bvh["joints"][1]["parent_name"], "Hips");
  EXPECT_EQ(bvh["rig"]["pelvis_name"], "Hips");
  EXPECT_EQ(bvh["rig"]["forward_axis"], "+Y");
  EXPECT_EQ(bvh["layout"]["pose_size"], 202);
  EXPECT_EQ(bvh["layout"]["input_size"], 404);
  EXPECT_NEAR(bvh["duration_s"].get<double>(), m.frame_count * m.frame_time, 1e-9);

  r = Shell(kSilk + " bvh2feat " + in.string() + " | " + kSilk + " info - --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  nlohmann::json feat = nlohmann::json::parse(r.out);
  EXPECT_EQ(feat["format"], "silk feature stream v1");
  EXPECT_EQ(feat["frames"], m.frame_count);
  EXPECT_EQ(feat["joints"], bvh["joints"]);
  EXPECT_EQ(feat["rig"], bvh["rig"]);

  r = Shell(kSilk + " info " + in.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("forward +Y"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("LeftToe"), std::string::npos) << r.out;
}

// Bad input: exit non-zero, exactly one line on stderr, and no output file (nor temporary).
void ExpectCleanFailure(const std::string& command, const fs::path& output) {
  fs::remove(output);
  Result r = Shell(command);
  EXPECT_NE(r.exit_code, 0) << command;
  EXPECT_EQ(test::StderrLines(r.err), 1) << command << "\n" << r.err;
  EXPECT_NE(r.err.find("error"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(output)) << command;
  for (const auto& entry : fs::directory_iterator(output.parent_path())) {
    EXPECT_EQ(entry.path().string().find(output.filename().string() + "."), std::string::npos)
        << "leftover " << entry.path();
  }
}

TEST_F(CliDataio, BadInputFailsCleanly) {
  const fs::path in = kData / "lafan1-excerpts" / "aiming1_subject1_walk.bvh";
  const std::string text = ReadWholeFile(in.string());
  const fs::path bad = kTmp / "bad";
  fs::create_directories(bad);
  const fs::path out = bad / "out.any";
  // Truncated BVH: cut in the middle of the motion.
  WriteFileAtomically((bad / "truncated.bvh").string(), text.substr(0, text.size() * 2 / 3));
  // NaN in a frame.
  std::string with_nan = text;
  size_t motion = with_nan.find("Frame Time");
  size_t line = with_nan.find('\n', motion) + 1;
  with_nan.replace(line, with_nan.find(' ', line) - line, "nan");
  WriteFileAtomically((bad / "nan.bvh").string(), with_nan);
  // One value missing from a motion line.
  std::string short_line = text;
  size_t second = short_line.find('\n', line) + 1;
  short_line.erase(second, short_line.find(' ', second) - second + 1);
  WriteFileAtomically((bad / "count.bvh").string(), short_line);
  WriteFileAtomically((bad / "garbage.feat").string(),
                      std::string("SILKFEAT\x01\0\0\0garbage", 19));
  WriteFileAtomically((bad / "noise.feat").string(), "not a feature stream at all");

  for (const std::string name : {"truncated.bvh", "nan.bvh", "count.bvh", "missing.bvh"}) {
    const std::string path = (bad / name).string();
    ExpectCleanFailure(kSilk + " bvh2feat " + path + " -o " + out.string(), out);
    ExpectCleanFailure(kSilk + " info " + path, out);
  }
  // Through a pipe: the consumer fails on the producer's empty output too.
  ExpectCleanFailure(kSilk + " bvh2feat < " + (bad / "nan.bvh").string() + " 2>/dev/null | " +
                         kSilk + " feat2bvh -o " + out.string(),
                     out);
  for (const std::string name : {"garbage.feat", "noise.feat", "missing.feat"}) {
    ExpectCleanFailure(kSilk + " feat2bvh " + (bad / name).string() + " -o " + out.string(), out);
  }
  // A truncated feature stream.
  Result r = Shell(kSilk + " bvh2feat " + in.string() + " | head -c 20000 > " +
                   (bad / "cut.feat").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  ExpectCleanFailure(kSilk + " feat2bvh " + (bad / "cut.feat").string() + " -o " + out.string(),
                     out);
  ExpectCleanFailure(kSilk + " info " + (bad / "cut.feat").string(), out);
}

// Our straight-limb clips (tests/data/README.md) through the real pipe with the default IK:
// within 1e-3 cm (an exact two-bone solve would move them by up to 0.011 cm).
TEST(CliStraightLimbs, RoundTripThroughPipesWithDefaultIk) {
  fs::create_directories(kTmp);
  for (const std::string name : {"cmu-like-tpose.bvh", "straight-leg-walk.bvh"}) {
    const fs::path in = fs::path(SILK_SOURCE_DIR) / "tests" / "data" / name;
    const fs::path out = kTmp / ("piped_" + name);
    Result r =
        Shell(kSilk + " bvh2feat " + in.string() + " | " + kSilk + " feat2bvh > " + out.string());
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const double e = MaxPositionError(ReadBvhFile(in.string()), ReadBvhFile(out.string()));
    std::printf("[ cli pipe ] %s: worst joint position error %.3g cm\n", name.c_str(), e);
    EXPECT_LT(e, 1e-3);
  }
}

// Skeletons without recognised hips or shoulders: bvh2feat refuses them in one line that says
// how to go on, and --pelvis NAME --forward AXIS round-trips them.
TEST(CliRig, UnrecognisedRigSaysHowToProceedAndTheWayOutRoundTrips) {
  const fs::path dir = kTmp / "rig";
  fs::create_directories(dir);
  // Hips, Spine, Head and one LeftLeg: a pelvis by name, but no left/right pair.
  const std::string torso =
      "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n"
      "  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n"
      "  JOINT Spine\n  {\n    OFFSET 0 12.5 0.3\n    CHANNELS 3 Zrotation Yrotation Xrotation\n"
      "    JOINT Head\n    {\n      OFFSET 0 45.25 1.5\n"
      "      CHANNELS 3 Zrotation Yrotation Xrotation\n"
      "      End Site\n      {\n        OFFSET 0 10 0\n      }\n    }\n  }\n"
      "  JOINT LeftLeg\n  {\n    OFFSET 9.3 -4.1 0\n    CHANNELS 3 Zrotation Yrotation Xrotation\n"
      "    End Site\n    {\n      OFFSET 0 -80.7 0\n    }\n  }\n}\n"
      "MOTION\nFrames: 3\nFrame Time: 0.033333\n"
      "312.5 91.25 -140.75 1.5 20 -2 0 0 3 0 0 -4 0 0 12\n"
      "313.75 91.5 -139.25 2.5 22 -1 0 1 4 0 0 -3 0 1 -8\n"
      "315.125 91.75 -137.5 3.5 24 0 1 2 5 0 1 -2 0 2 -25\n";
  // A prop or camera: one joint, rotations listed before positions, no children.
  const std::string camera =
      "HIERARCHY\nROOT Camera\n{\n  OFFSET 0 0 0\n"
      "  CHANNELS 6 Zrotation Xrotation Yrotation Xposition Yposition Zposition\n"
      "  End Site\n  {\n    OFFSET 0 0 -1\n  }\n}\n"
      "MOTION\nFrames: 2\nFrame Time: 0.041667\n"
      "0.5 -10 35 250.75 160.5 -420.25\n"
      "0.75 -11 36.5 251.5 160.25 -418.5\n";
  WriteFileAtomically((dir / "torso.bvh").string(), torso);
  WriteFileAtomically((dir / "camera.bvh").string(), camera);
  const fs::path out = dir / "out.feat";
  for (const auto& [name, pelvis] : std::vector<std::pair<std::string, std::string>>{
           {"torso.bvh", "Hips"}, {"camera.bvh", "Camera"}}) {
    const std::string in = (dir / name).string();
    fs::remove(out);
    Result r = Shell(kSilk + " bvh2feat " + in + " -o " + out.string());
    EXPECT_NE(r.exit_code, 0) << name;
    EXPECT_EQ(test::StderrLines(r.err), 1) << r.err;
    EXPECT_NE(r.err.find("error"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("--pelvis NAME --forward AXIS"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("+X -X +Y -Y +Z -Z"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(out)) << name;
    std::printf("[ cli rig  ] %s: %s", name.c_str(), r.err.c_str());
    // The way out it names, through the pipe with the default IK (no legs found: none run).
    const fs::path back = dir / ("back_" + name);
    r = Shell(kSilk + " bvh2feat " + in + " --pelvis " + pelvis + " --forward +Z | " + kSilk +
              " feat2bvh -o " + back.string());
    ASSERT_EQ(r.exit_code, 0) << name << ": " << r.err;
    EXPECT_EQ(r.err, "");
    const Motion original = ReadBvhFile(in);
    const Motion rebuilt = ReadBvhFile(back.string());
    EXPECT_TRUE(rebuilt.skeleton == original.skeleton) << name;
    EXPECT_LT(MaxPositionError(original, rebuilt), 1e-4) << name;
  }
}

}  // namespace
}  // namespace silk
