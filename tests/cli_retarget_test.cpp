// silk retarget end to end through bash pipes on the shared clips: Bandai Namco onto LaFAN1,
// CMU ASF at 120 fps onto the shipped model's rig, folders, pipes, and bad input (one error
// line, a non-zero exit, no output file).

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "dataio/bvh.h"
#include "dataio/feature_stream.h"
#include "dataio/fk.h"
#include "lib/util/atomic_file.h"
#include "tests/cli_harness.h"

namespace silk {
namespace {

namespace fs = std::filesystem;

const fs::path kTmp = fs::path(SILK_TEST_TMP) / "cli_retarget";
const std::string kData = SILK_SHARED_DATA;
const std::string kBandai = kData + "/bandai-namco-1/dataset-1_walk_normal_001.bvh";
const std::string kLafan = kData + "/lafan1/walk4_subject1.bvh";
const std::string kCmu120 = kData + "/other-rigs/cmu-asf-names_120fps_walk_speed_variation.bvh";
const std::string kModel = std::string(SILK_SOURCE_DIR) + "/models/silk-small-lafan1.safetensors";

using Result = test::ShellResult;

// Runs a bash command line (with pipefail) in which "silk " stands for the executable.
Result Bash(const std::string& line) {
  fs::create_directories(kTmp);
  return test::RunShell(test::WithSilk(line), (kTmp / "stderr.txt").string());
}

std::string Tmp(const std::string& name) { return (kTmp / name).string(); }

int Lines(const std::string& text) {
  int n = 0;
  for (char c : text) n += c == '\n';
  return n;
}

std::vector<std::string> JointNames(const Skeleton& skeleton) {
  std::vector<std::string> names;
  for (const Joint& joint : skeleton.joints) names.push_back(joint.name);
  return names;
}

// Mean world height (+Y) of joint `name` over the clip.
double MeanHeight(const Motion& motion, const std::string& name) {
  const int j = motion.skeleton.find(name);
  EXPECT_GE(j, 0) << name;
  if (j < 0) return 0;
  double sum = 0;
  for (int f = 0; f < motion.frame_count; ++f) sum += GlobalPoseOf(motion, f).position[j].y();
  return sum / motion.frame_count;
}

// Thigh + shin of both sides, halved, measured between the joints' world positions at frame 0.
double LegLength(const Motion& motion, const std::vector<std::string>& left,
                 const std::vector<std::string>& right) {
  const GlobalPose pose = GlobalPoseOf(motion, 0);
  double sum = 0;
  for (const auto* side : {&left, &right}) {
    std::vector<int> j;
    for (const std::string& name : *side) j.push_back(motion.skeleton.find(name));
    for (int i : j) EXPECT_GE(i, 0);
    if (j[0] < 0 || j[1] < 0 || j[2] < 0) return 0;
    sum += (pose.position[j[1]] - pose.position[j[0]]).norm() +
           (pose.position[j[2]] - pose.position[j[1]]).norm();
  }
  return sum / 2;
}

// `line` fails: exit non-zero, one stderr line naming `message`, `output` not written (nor a
// temporary of it).
void ExpectRefused(const std::string& line, const std::string& output, const std::string& message) {
  fs::remove_all(output);
  const Result r = Bash(line);
  EXPECT_NE(r.exit_code, 0) << line;
  EXPECT_EQ(test::StderrLines(r.err), 1) << line << "\n" << r.err;
  EXPECT_NE(r.err.find("silk retarget: error: "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(message), std::string::npos) << line << "\n" << r.err;
  EXPECT_TRUE(r.out.empty()) << line;
  EXPECT_FALSE(fs::exists(output)) << line;
  const fs::path parent = fs::path(output).parent_path();
  for (const auto& entry : fs::directory_iterator(parent))
    EXPECT_EQ(entry.path().filename().string().find(fs::path(output).filename().string() + "."),
              std::string::npos)
        << "leftover " << entry.path();
}

// A four-legged rig without arms: a body with four three-bone legs going down, a neck and head
// going forward, a tail.
std::string QuadrupedBvh() {
  std::string text = "HIERARCHY\nROOT Body\n{\n\tOFFSET 0 0 0\n"
                     "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n";
  auto chain = [&](const std::vector<std::string>& names, const std::string& first_offset,
                   const std::string& step) {
    std::string closing;
    for (size_t i = 0; i < names.size(); ++i) {
      text += "\tJOINT " + names[i] + "\n\t{\n\t\tOFFSET " + (i == 0 ? first_offset : step) +
              "\n\t\tCHANNELS 3 Zrotation Xrotation Yrotation\n";
      closing += "\t}\n";
    }
    text += "\tEnd Site\n\t{\n\t\tOFFSET " + step + "\n\t}\n" + closing;
  };
  chain({"fl_a", "fl_b", "fl_c"}, "10 0 25", "0 -14 0");
  chain({"fr_a", "fr_b", "fr_c"}, "-10 0 25", "0 -14 0");
  chain({"hl_a", "hl_b", "hl_c"}, "10 0 -25", "0 -14 0");
  chain({"hr_a", "hr_b", "hr_c"}, "-10 0 -25", "0 -14 0");
  chain({"neck", "skull"}, "0 5 30", "0 6 8");
  chain({"tail1", "tail2"}, "0 2 -30", "0 0 -10");
  text += "}\nMOTION\nFrames: 3\nFrame Time: 0.0333333\n";
  const int channels = 6 + 3 * (4 * 3 + 2 + 2);
  for (int f = 0; f < 3; ++f) {
    for (int c = 0; c < channels; ++c)
      text += (c ? " " : "") + std::string(c == 1 ? "45" : c == 0 ? std::to_string(f) : "0");
    text += "\n";
  }
  return text;
}

class CliRetarget : public ::testing::Test {
 protected:
  void SetUp() override {
    for (const std::string& p : {kBandai, kLafan, kCmu120})
      if (!fs::exists(p)) GTEST_SKIP() << "no shared data: " << p;
    fs::create_directories(kTmp);
  }
};

TEST_F(CliRetarget, BandaiNamcoOntoLafanTake) {
  const std::string out = Tmp("bandai_on_lafan.bvh");
  fs::remove(out);
  const Result r = Bash("silk retarget " + kBandai + " --to " + kLafan + " -o " + out);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(r.out.empty());
  EXPECT_EQ(test::StderrLines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("mapped 21 of the input's 22 joints onto the target's 22 (input: names (Bandai Namco)"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("; target: names (LaFAN1))"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("joint_Root"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("195 frames at 30 fps -> 195 at 30 fps"), std::string::npos) << r.err;

  const Motion in = ReadBvhFile(kBandai);
  const Motion target = ReadBvhFile(kLafan);
  const Motion got = ReadBvhFile(out);
  EXPECT_EQ(JointNames(got.skeleton), JointNames(target.skeleton));
  EXPECT_TRUE(got.skeleton == target.skeleton);  // hierarchy, channels and offsets
  EXPECT_EQ(got.frame_count, in.frame_count);
  EXPECT_NEAR(got.fps(), 30.0, 1e-2);
  EXPECT_DOUBLE_EQ(got.frame_time, target.frame_time);

  // The hips' height scales with the legs.
  const double scale = LegLength(target, {"LeftUpLeg", "LeftLeg", "LeftFoot"},
                                 {"RightUpLeg", "RightLeg", "RightFoot"}) /
                       LegLength(in, {"UpperLeg_L", "LowerLeg_L", "Foot_L"},
                                 {"UpperLeg_R", "LowerLeg_R", "Foot_R"});
  EXPECT_GT(scale, 1.0);
  EXPECT_LT(scale, 1.15);
  const char* scale_at = std::strstr(r.err.c_str(), "; scale ");
  ASSERT_NE(scale_at, nullptr) << r.err;
  EXPECT_NEAR(std::atof(scale_at + 8), scale, 0.01 * scale) << r.err;
  const double in_height = MeanHeight(in, "Hips");
  const double out_height = MeanHeight(got, "Hips");
  EXPECT_GT(in_height, 80);  // cm
  EXPECT_NEAR(out_height, in_height * scale, 0.05 * in_height * scale);
  // It walks as far, scaled: the hips' horizontal path from the first to the last frame.
  const int hips_in = in.skeleton.find("Hips"), hips_out = got.skeleton.find("Hips");
  const Vec3 d_in = GlobalPoseOf(in, in.frame_count - 1).position[hips_in] -
                    GlobalPoseOf(in, 0).position[hips_in];
  const Vec3 d_out = GlobalPoseOf(got, got.frame_count - 1).position[hips_out] -
                     GlobalPoseOf(got, 0).position[hips_out];
  EXPECT_GT(std::hypot(d_in.x(), d_in.z()), 100);
  EXPECT_NEAR(std::hypot(d_out.x(), d_out.z()), scale * std::hypot(d_in.x(), d_in.z()),
              0.05 * scale * std::hypot(d_in.x(), d_in.z()));
}

TEST_F(CliRetarget, Cmu120FpsOntoTheModelIsResampledTo30Fps) {
  if (!fs::exists(kModel)) GTEST_SKIP() << "no model " << kModel;
  const std::string out = Tmp("cmu_on_model.bvh");
  fs::remove(out);
  const Result r = Bash("silk retarget " + kCmu120 + " --to " + kModel + " -o " + out);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(test::StderrLines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("(input: names (CMU ASF)"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("644 frames at 120 fps -> 161 at 30 fps"), std::string::npos) << r.err;
  const Motion in = ReadBvhFile(kCmu120);
  const Motion got = ReadBvhFile(out);
  ASSERT_EQ(in.frame_count, 644);
  EXPECT_NEAR(got.fps(), 30.0, 1e-3);
  // Frames at k / 30 s over the clip's (644 - 1) / 120.005 s: a quarter of them.
  EXPECT_EQ(got.frame_count, static_cast<int>(std::floor((in.frame_count - 1) * 30.0 / in.fps() + 1e-6)) + 1);
  EXPECT_NEAR(got.frame_count, in.frame_count / 4.0, 2);
  // The model's skeleton: LaFAN1's 22 joints.
  const Motion lafan = ReadBvhFile(kLafan);
  EXPECT_EQ(JointNames(got.skeleton), JointNames(lafan.skeleton));
  const double height = MeanHeight(got, "Hips");
  EXPECT_GT(height, 70);  // LaFAN1 units (cm): a walk's hips
  EXPECT_LT(height, 110);

  // --fps overrides the model's rate.
  const Result r60 = Bash("silk retarget " + kCmu120 + " --to " + kModel + " --fps 60 -o " + out);
  ASSERT_EQ(r60.exit_code, 0) << r60.err;
  const Motion got60 = ReadBvhFile(out);
  EXPECT_NEAR(got60.fps(), 60.0, 1e-3);
  EXPECT_NEAR(got60.frame_count, in.frame_count / 2.0, 2);
}

TEST_F(CliRetarget, FolderToFolder) {
  const fs::path in = kTmp / "in_folder";
  const fs::path out = kTmp / "out_folder";
  fs::remove_all(in);
  fs::remove_all(out);
  fs::create_directories(in);
  fs::copy_file(kBandai, in / "walk.bvh");
  fs::copy_file(kCmu120, in / "cmu.bvh");
  { std::ofstream(in / "notes.txt") << "not a clip\n"; }
  const Result r = Bash("silk retarget " + in.string() + " --to " + kLafan + " -o " + out.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(test::StderrLines(r.err), 2) << r.err;
  // Name order: cmu.bvh first.
  EXPECT_NE(r.err.find("[1/2] " + (in / "cmu.bvh").string()), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("[2/2] " + (in / "walk.bvh").string()), std::string::npos) << r.err;
  std::vector<std::string> written;
  for (const auto& entry : fs::directory_iterator(out)) written.push_back(entry.path().filename());
  std::sort(written.begin(), written.end());
  EXPECT_EQ(written, (std::vector<std::string>{"cmu.bvh", "walk.bvh"}));
  const Motion lafan = ReadBvhFile(kLafan);
  const Motion walk = ReadBvhFile((out / "walk.bvh").string());
  const Motion cmu = ReadBvhFile((out / "cmu.bvh").string());
  EXPECT_EQ(JointNames(walk.skeleton), JointNames(lafan.skeleton));
  EXPECT_EQ(JointNames(cmu.skeleton), JointNames(lafan.skeleton));
  EXPECT_EQ(walk.frame_count, 195);
  EXPECT_NEAR(cmu.frame_count, 161, 1);

  // Several files write a folder too, as feature streams with --output-format feat.
  const fs::path feats = kTmp / "out_feats";
  fs::remove_all(feats);
  const Result f = Bash("silk retarget " + kBandai + " " + kCmu120 + " --to " + kModel +
                        " --output-format feat -o " + feats.string());
  ASSERT_EQ(f.exit_code, 0) << f.err;
  EXPECT_EQ(test::StderrLines(f.err), 2) << f.err;
  const FeatureClip clip = ReadFeatureStreamFile((feats / "dataset-1_walk_normal_001.feat").string());
  EXPECT_EQ(clip.poses.rows(), 195);
  EXPECT_EQ(clip.header.rig.pelvis, 0);  // the model's rig: Hips, forward +Y
  EXPECT_TRUE(fs::exists(feats / "cmu-asf-names_120fps_walk_speed_variation.feat"));
}

TEST_F(CliRetarget, ThroughPipes) {
  // A feature stream on stdin, out on stdout in the same format.
  Result r = Bash("silk bvh2feat " + kBandai + " | silk retarget - --to " + kLafan +
                  " | silk info - --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  nlohmann::json info = nlohmann::json::parse(r.out);
  EXPECT_EQ(info["format"], "silk feature stream v1");
  EXPECT_EQ(info["frames"], 195);
  EXPECT_EQ(info["joints"].size(), 22u);
  EXPECT_EQ(info["rig"]["pelvis_name"], "Hips");
  EXPECT_EQ(info["rig"]["forward_axis"], "+Y");
  EXPECT_EQ(Lines(r.err), 1) << r.err;  // retarget's line; bvh2feat and info print nothing
  EXPECT_NE(r.err.find("<stdin>: mapped 21"), std::string::npos) << r.err;

  // BVH on stdin, BVH on stdout, onto the model; then BVH -> features of the model's rig.
  r = Bash("cat " + kCmu120 + " | silk retarget - --to " + kModel + " -o - | silk info - --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  info = nlohmann::json::parse(r.out);
  EXPECT_EQ(info["format"], "BVH");
  EXPECT_EQ(info["frames"], 161);
  EXPECT_NEAR(info["fps"].get<double>(), 30.0, 1e-3);
  r = Bash("silk retarget " + kCmu120 + " --to " + kModel + " --output-format feat | silk info - --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  info = nlohmann::json::parse(r.out);
  EXPECT_EQ(info["format"], "silk feature stream v1");
  EXPECT_EQ(info["frames"], 161);
  EXPECT_EQ(info["rig"]["pelvis_name"], "Hips");
  EXPECT_EQ(info["rig"]["forward_axis"], "+Y");
}

TEST_F(CliRetarget, BadInputWritesNothing) {
  const std::string quadruped = Tmp("quadruped.bvh");
  WriteFileAtomically(quadruped, QuadrupedBvh());
  ASSERT_EQ(Bash("silk info " + quadruped).exit_code, 0);  // a valid BVH file
  const std::string out = Tmp("bad_out.bvh");
  ExpectRefused("silk retarget " + quadruped + " --to " + kLafan + " -o " + out, out,
                quadruped + ": not a humanoid rig");
  // A quadruped target.
  ExpectRefused("silk retarget " + kBandai + " --to " + quadruped + " -o " + out, out,
                "--to " + quadruped + ": not a humanoid rig");
  // A map file naming a joint the clip lacks, or one slot twice.
  const std::string missing = Tmp("missing.map");
  WriteFileAtomically(missing, "# Bandai Namco\nUpperLeg_L thigh_l\nNoSuchJoint shin_l\n");
  ExpectRefused("silk retarget " + kBandai + " --to " + kLafan + " --joint-map " + missing +
                    " -o " + out,
                out, missing + ":3: no joint 'NoSuchJoint'");
  const std::string twice = Tmp("twice.map");
  WriteFileAtomically(twice, "UpperLeg_L thigh_l\nUpperLeg_R thigh_l\n");
  ExpectRefused("silk retarget " + kBandai + " --to " + kLafan + " --joint-map " + twice +
                    " -o " + out,
                out, twice + ":2: slot thigh_l given twice");
  // Frame rates below 10 fps: asked for, or the input's.
  ExpectRefused("silk retarget " + kBandai + " --to " + kLafan + " --fps 5 -o " + out, out,
                "--fps 5: below the 10 fps");
  std::string slow = ReadWholeFile(kBandai);
  const size_t at = slow.find("Frame Time:\t0.0333333");
  ASSERT_NE(at, std::string::npos);
  slow.replace(at, 21, "Frame Time:\t0.2");
  const std::string slow_path = Tmp("slow.bvh");
  WriteFileAtomically(slow_path, slow);
  ExpectRefused("silk retarget " + slow_path + " --to " + kLafan + " -o " + out, out,
                slow_path + ": 5 fps is below the 10 fps");
  // Not a clip, and not a target.
  const std::string text = Tmp("text.bvh");
  WriteFileAtomically(text, "hello\n");
  ExpectRefused("silk retarget " + text + " --to " + kLafan + " -o " + out, out,
                "neither a BVH file");
  ExpectRefused("silk retarget " + kBandai + " --to " + text + " -o " + out, out,
                "neither a BVH file");

  // A folder with one bad clip: every map is checked first, so no folder and no file.
  const fs::path in = kTmp / "bad_folder";
  fs::remove_all(in);
  fs::create_directories(in);
  fs::copy_file(kBandai, in / "a_walk.bvh");
  fs::copy_file(quadruped, in / "b_quadruped.bvh");
  const std::string folder_out = Tmp("bad_folder_out");
  ExpectRefused("silk retarget " + in.string() + " --to " + kLafan + " -o " + folder_out,
                folder_out, (in / "b_quadruped.bvh").string() + ": not a humanoid rig");
  // Two inputs writing the same name, and an output over its input.
  ExpectRefused("silk retarget " + kBandai + " " + (in / "a_walk.bvh").string() + " " + kBandai +
                    " --to " + kLafan + " -o " + folder_out,
                folder_out, "would both write");
  const std::string copy = Tmp("copy.bvh");
  fs::copy_file(kBandai, copy, fs::copy_options::overwrite_existing);
  const Result self = Bash("silk retarget " + copy + " --to " + kLafan + " -o " + copy);
  EXPECT_NE(self.exit_code, 0);
  EXPECT_EQ(test::StderrLines(self.err), 1) << self.err;
  EXPECT_EQ(ReadWholeFile(copy), ReadWholeFile(kBandai));
}

// silk fill on a clip of another rig: mapped onto the model's, filled, mapped back; one stderr
// line says what was mapped, and every frame outside the gap is the input's (to the 6 decimals
// BVH output keeps).
TEST(CliFillThroughMap, BandaiClipThroughAPipeKeepsTheGivenFrames) {
  const Result r = Bash("cat " + kBandai + " | silk fill - --gap 60:90 --key 75 -o -");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("mapped 21 of the input's 22 joints"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("unmapped, interpolated: joint_Root"), std::string::npos) << r.err;
  const Motion input = ReadBvhFile(kBandai);
  const Motion output = ParseBvh(r.out, "stdout");
  ASSERT_EQ(output.frame_count, input.frame_count);
  ASSERT_EQ(JointNames(output.skeleton), JointNames(input.skeleton));
  const int channels = input.skeleton.channel_count();
  double inside = 0;
  for (int f = 0; f < input.frame_count; ++f) {
    double worst = 0;
    for (int c = 0; c < channels; ++c)
      worst = std::max(worst, std::abs(input.frame(f)[c] - output.frame(f)[c]));
    if (f <= 60 || f >= 90 || f == 75) {
      EXPECT_LT(worst, 1e-5) << "frame " << f;
    } else {
      inside = std::max(inside, worst);
    }
  }
  EXPECT_GT(inside, 1e-3);  // the gap was generated, not copied
}

// What lies inside a gap is replaced: it changes neither the rig's profile nor the fill.
TEST(CliFillThroughMap, TheGapsOwnFramesDoNotChangeTheFill) {
  Motion held = ReadBvhFile(kBandai);
  const int channels = held.skeleton.channel_count();
  for (int f = 61; f < 90; ++f)
    if (f != 75) std::copy(held.frame(60), held.frame(60) + channels, held.frame(f));
  const std::string held_path = Tmp("bandai_held.bvh");
  WriteFileAtomically(held_path, FormatBvh(held));
  const Result a = Bash("silk fill " + kBandai + " --gap 60:90 --key 75 -o -");
  const Result b = Bash("silk fill " + held_path + " --gap 60:90 --key 75 -o -");
  ASSERT_EQ(a.exit_code, 0) << a.err;
  ASSERT_EQ(b.exit_code, 0) << b.err;
  const Motion ma = ParseBvh(a.out, "a"), mb = ParseBvh(b.out, "b");
  double worst = 0;
  for (int f = 61; f < 90; ++f) {
    const GlobalPose pa = GlobalPoseOf(ma, f), pb = GlobalPoseOf(mb, f);
    for (size_t j = 0; j < pa.position.size(); ++j)
      worst = std::max(worst, (pa.position[j] - pb.position[j]).norm());
  }
  EXPECT_LT(worst, 1e-3);  // cm; BVH text keeps 6 decimals
}

TEST(CliFillThroughMap, ARigWithoutArmsIsOneErrorLineAndNoOutput) {
  // A prop: one chain of joints, no legs or arms.
  const std::string prop = Tmp("prop.bvh");
  WriteFileAtomically(prop,
                      "HIERARCHY\nROOT Base\n{\n\tOFFSET 0 0 0\n\tCHANNELS 6 Xposition "
                      "Yposition Zposition Zrotation Xrotation Yrotation\n\tJOINT Pole\n\t{\n"
                      "\t\tOFFSET 0 10 0\n\t\tCHANNELS 3 Zrotation Xrotation Yrotation\n"
                      "\t\tEnd Site\n\t\t{\n\t\t\tOFFSET 0 10 0\n\t\t}\n\t}\n}\n"
                      "MOTION\nFrames: 40\nFrame Time: 0.0333333\n" +
                          [] {
                            std::string lines;
                            for (int f = 0; f < 40; ++f) lines += "0 0 0 0 0 0 0 0 0\n";
                            return lines;
                          }());
  const std::string out = Tmp("prop_filled.bvh");
  fs::remove(out);
  const Result r = Bash("silk fill " + prop + " --gap 15:30 -o " + out);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(test::StderrLines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("humanoid"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
}

TEST(CliFillThroughMap, AClipBelowTenFramesASecondIsOneErrorLineAndNoOutput) {
  // The Bandai Namco clip declared at 5 fps (Frame Time 0.2).
  std::string bytes = ReadWholeFile(kBandai);
  const size_t at = bytes.find("Frame Time:");
  ASSERT_NE(at, std::string::npos);
  bytes.replace(at, bytes.find('\n', at) - at, "Frame Time:\t0.2");
  const std::string slow = Tmp("bandai_5fps.bvh");
  WriteFileAtomically(slow, bytes);
  const std::string out = Tmp("bandai_5fps_filled.bvh");
  fs::remove(out);
  const Result r = Bash("silk fill " + slow + " --gap 60:90 -o " + out);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(test::StderrLines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("below the 10 fps"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  // Interpolation needs no map and no frame rate.
  const Result interp = Bash("silk fill " + slow + " --gap 60:90 --interp -o " + out);
  EXPECT_EQ(interp.exit_code, 0) << interp.err;
  EXPECT_TRUE(fs::exists(out));
}

// The context a gap needs is the model's 10 frames at its 30 fps: at the clip's own rate, 9
// frames at 24 fps (a gap may start at frame 8), 37 at 120 fps.
TEST(CliFillThroughMap, TheContextIsCountedAtTheModelsFrameRate) {
  Motion clip = ReadBvhFile(kBandai);
  clip.frame_time = 1.0 / 24.0;
  const std::string slow = Tmp("bandai_24fps.bvh");
  WriteFileAtomically(slow, FormatBvh(clip));
  const Result ok = Bash("silk fill " + slow + " --gap 8:21 -o -");
  EXPECT_EQ(ok.exit_code, 0) << ok.err;
  const Result early = Bash("silk fill " + slow + " --gap 7:21 -o -");
  EXPECT_NE(early.exit_code, 0);
  EXPECT_EQ(test::StderrLines(early.err), 1) << early.err;
  EXPECT_NE(early.err.find("gap 7:21 needs 9 context frames before frame 7"), std::string::npos)
      << early.err;
  clip.frame_time = 1.0 / 120.0;
  const std::string fast = Tmp("bandai_120fps.bvh");
  WriteFileAtomically(fast, FormatBvh(clip));
  const Result late = Bash("silk fill " + fast + " --gap 30:60 -o -");
  EXPECT_NE(late.exit_code, 0);
  EXPECT_NE(late.err.find("gap 30:60 needs 37 context frames before frame 30"), std::string::npos)
      << late.err;
}

TEST(CliRetargetHelp, HelpNamesTheOptions) {
  const Result r = Bash("silk retarget --help");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* word : {"usage: silk retarget IN... --to TARGET", "--to", "--output", "--fps",
                           "--joint-map", "--output-format"})
    EXPECT_NE(r.out.find(word), std::string::npos) << word << "\n" << r.out;
  const Result none = Bash("silk retarget " + kBandai);
  EXPECT_EQ(none.exit_code, 1);
  EXPECT_NE(none.err.find("no target given"), std::string::npos) << none.err;
}

}  // namespace
}  // namespace silk
