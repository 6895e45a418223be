// The round-trip property (docs/reliability.md) over mutated inputs: whatever silk's writers
// produce from an input its readers accepted, its readers accept again. Each stage (the library
// calls behind bvh2feat, fill --interp and feat2bvh) may refuse with a silk::Error, but a
// writer that succeeds must have written something that reads back (the same skeleton, the
// same frames).
// Mutants: a small BVH with extreme numbers, odd names, channel lists and depths, and feature
// streams whose JSON header is edited (names, channels, parents, offsets) and whose frames hold
// values at the float32 limits.

#include <gtest/gtest.h>

#include <cfloat>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "dataio/bvh.h"
#include "dataio/feature_stream.h"
#include "dataio/features.h"
#include "dataio/reconstruct.h"
#include "lib/util/error.h"
#include "lib/fill/fill_clip.h"
#include "lib/windows/gaps.h"

namespace silk {
namespace {

// A 7-joint pair of legs with End Sites; 24 frames so that a gap 10:14 fits.
std::string BaseBvh() {
  std::string text =
      "HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 90 0\n"
      "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n";
  for (const char* side : {"Left", "Right"}) {
    const std::string x = std::string(side) == "Left" ? "10" : "-10";
    text += std::string("\tJOINT ") + side + "UpLeg\n\t{\n\t\tOFFSET " + x +
            " 0 0\n\t\tCHANNELS 3 Zrotation Yrotation Xrotation\n"
            "\t\tJOINT " +
            side +
            "Leg\n\t\t{\n\t\t\tOFFSET 0 -40 0\n"
            "\t\t\tCHANNELS 3 Zrotation Yrotation Xrotation\n"
            "\t\t\tJOINT " +
            side +
            "Foot\n\t\t\t{\n\t\t\t\tOFFSET 0 -40 0\n"
            "\t\t\t\tCHANNELS 3 Zrotation Yrotation Xrotation\n"
            "\t\t\t\tEnd Site\n\t\t\t\t{\n\t\t\t\t\tOFFSET 0 0 10\n\t\t\t\t}\n"
            "\t\t\t}\n\t\t}\n\t}\n";
  }
  text += "}\nMOTION\nFrames: 24\nFrame Time: 0.033333\n";
  for (int f = 0; f < 24; ++f) {
    text += std::to_string(f * 2.5) + " 90 " + std::to_string(f * 0.5);
    for (int c = 0; c < 21; ++c) text += " " + std::to_string((f * 7 + c * 13) % 60 - 30);
    text += "\n";
  }
  return text;
}

struct Outcome {
  int accepted = 0, refused = 0;
};

// Runs `stage`; a silk::Error is a refusal, anything else escaping fails the test.
bool Try(const std::string& what, const std::function<void()>& stage, Outcome* outcome) {
  try {
    stage();
    ++outcome->accepted;
    return true;
  } catch (const Error& e) {
    ++outcome->refused;
    EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos) << what << ": " << e.what();
    return false;
  }
}

// The property for one motion the BVH reader accepted.
void CheckMotion(const Motion& motion, const std::string& what, Outcome* outcome) {
  // BVH writer -> reader (fill BVH -> BVH, feat2bvh's last step).
  std::string bvh;
  if (Try(
          what + " format", [&] { bvh = FormatBvh(motion); }, outcome)) {
    Motion back;
    ASSERT_NO_THROW(back = ParseBvh(bvh, "rewritten.bvh")) << what << "\n" << bvh.substr(0, 2000);
    EXPECT_TRUE(back.skeleton == motion.skeleton) << what;
    EXPECT_EQ(back.frame_count, motion.frame_count) << what;
  }
  // fill --interp on a copy.
  Motion filled = motion;
  if (Try(
          what + " interp",
          [&] {
            InterpolateMotionGaps(&filled, ValidateGaps({Gap{10, 14}}, filled.frame_count));
            bvh = FormatBvh(filled);
          },
          outcome)) {
    ASSERT_NO_THROW(ParseBvh(bvh, "filled.bvh")) << what;
  }
  // bvh2feat -> stream reader -> feat2bvh -> BVH reader.
  FeatureClip clip;
  std::string stream;
  if (!Try(
          what + " bvh2feat",
          [&] {
            clip.header.skeleton = motion.skeleton;
            clip.header.frame_time = motion.frame_time;
            clip.header.rig = DetectFeatureRig(motion);
            clip.poses = PosesOf(motion, clip.header.rig);
            stream = FormatFeatureStream(clip);
          },
          outcome)) {
    return;
  }
  FeatureClip read;
  ASSERT_NO_THROW(read = ParseFeatureStream(stream, "bvh2feat.feat")) << what;
  EXPECT_TRUE(read.header.skeleton == motion.skeleton) << what;
  if (Try(
          what + " feat2bvh",
          [&] {
            ReconstructOptions options;
            options.ik_chains = FindIkChains(read.header.skeleton, IkMode::kLegs);
            bvh = FormatBvh(
                MotionOfPoses(read.poses, read.header.skeleton, read.header.frame_time, options));
          },
          outcome)) {
    ASSERT_NO_THROW(ParseBvh(bvh, "feat2bvh.bvh")) << what;
  }
}

std::vector<std::pair<std::string, std::string>> BvhMutants() {
  const std::string base = BaseBvh();
  std::vector<std::pair<std::string, std::string>> mutants = {{"base", base}};
  auto replace = [&](const std::string& name, const std::string& from, const std::string& to) {
    std::string text = base;
    const size_t at = text.find(from);
    if (at != std::string::npos) text.replace(at, from.size(), to);
    mutants.emplace_back(name, text);
  };
  // Extreme numbers in offsets and motion values.
  for (const char* value : {"1e39", "3.4e38", "-3.4028234e38", "1e30", "1e-320", "-0", "+7",
                            "340282346638528859811704183484516925440"}) {
    replace(std::string("offset ") + value, "OFFSET 10 0 0",
            std::string("OFFSET ") + value + " 0 0");
    replace(std::string("end site ") + value, "OFFSET 0 0 10", std::string("OFFSET 0 0 ") + value);
    replace(std::string("value ") + value, "\n0.000000 90 0.000000",
            std::string("\n") + value + " 90 0.000000");
    replace(std::string("angle ") + value, "\n0.000000 90 0.000000 -30",
            std::string("\n0.000000 90 0.000000 ") + value);
  }
  // Names the reader accepts in odd forms.
  for (const char* name :
       {"Left Up Leg", "a{b", "}", "\xC3\xA9t\xC3\xA9", "L\xFFLeg", "x\ry", "Hips2", "LeftLeg"}) {
    replace(std::string("name ") + name, "JOINT LeftUpLeg", std::string("JOINT ") + name);
  }
  replace("brace on name line", "JOINT LeftLeg\n\t\t{", "JOINT LeftLeg {");
  // Channel lists: none, one, positions on a child, 6, other orders.
  replace("no channels", "\t\tCHANNELS 3 Zrotation Yrotation Xrotation\n\t\tJOINT",
          "\t\tCHANNELS 0\n\t\tJOINT");
  replace("one channel", "CHANNELS 3 Zrotation Yrotation Xrotation\n\t\t\tJOINT",
          "CHANNELS 1 Yrotation\n\t\t\tJOINT");
  replace("xyz order", "CHANNELS 3 Zrotation Yrotation Xrotation",
          "CHANNELS 3 xrotation YROTATION Zrotation");
  return mutants;
}

// The hierarchy deep as the reader allows (512 levels below the root), and one level more.
std::string ChainBvh(int depth) {
  std::string text =
      "HIERARCHY\nROOT j0\n{\nOFFSET 0 0 0\nCHANNELS 3 Xposition Yposition Zposition\n";
  for (int d = 1; d <= depth; ++d) text += "JOINT j" + std::to_string(d) + "\n{\nOFFSET 0 1 0\n";
  for (int d = 0; d <= depth; ++d) text += "}\n";
  return text + "MOTION\nFrames: 1\nFrame Time: 0.1\n0 0 0\n";
}

TEST(RoundTripProperty, EveryAcceptedBvhMutantReadsBackAfterEveryWriter) {
  Outcome outcome;
  std::mt19937 rng(15);
  std::vector<std::pair<std::string, std::string>> mutants = BvhMutants();
  // Plus random edits of the base file: a byte from a number-ish alphabet, or a whole number
  // replaced by an extreme one.
  const std::string base = BaseBvh();
  const std::string alphabet = "0123456789.-+eE \t{}x";
  const char* extremes[] = {"1e38", "-3.4e38", "1e39", "1e-300", "-0", "9e15", "123456789012"};
  for (int i = 0; i < 600; ++i) {
    std::string text = base;
    const size_t at = std::uniform_int_distribution<size_t>(0, text.size() - 1)(rng);
    if (i % 2 == 0) {
      text[at] = alphabet[std::uniform_int_distribution<size_t>(0, alphabet.size() - 1)(rng)];
    } else {
      const size_t begin = text.find_first_of("-0123456789", at);
      if (begin == std::string::npos) continue;
      const size_t end = text.find_first_of(" \n", begin);
      text.replace(begin, end - begin, extremes[i / 2 % 7]);
    }
    mutants.emplace_back("random " + std::to_string(i), text);
  }
  int parsed = 0;
  for (const auto& [name, text] : mutants) {
    Motion motion;
    try {
      motion = ParseBvh(text, name);
    } catch (const Error&) {
      continue;
    }
    ++parsed;
    CheckMotion(motion, name, &outcome);
  }
  EXPECT_GT(parsed, 200);  // enough mutants reach the writers
  EXPECT_GT(outcome.accepted, 100);
  EXPECT_GT(outcome.refused, 0);  // e.g. 1e30 positions: features beyond float32
}

TEST(RoundTripProperty, DeepestAcceptedChainWritesAndReadsBack) {
  Outcome outcome;
  const Motion deepest = ParseBvh(ChainBvh(kMaxSkeletonDepth), "chain.bvh");
  EXPECT_EQ(deepest.skeleton.joint_count(), kMaxSkeletonDepth + 1);
  const Motion back = ParseBvh(FormatBvh(deepest), "rewritten.bvh");
  EXPECT_TRUE(back.skeleton == deepest.skeleton);
  EXPECT_THROW(ParseBvh(ChainBvh(kMaxSkeletonDepth + 1), "deeper.bvh"), Error);
}

// A stream built from the base clip, with its skeleton edited as a JSON header could be.
std::vector<std::pair<std::string, FeatureClip>> StreamMutants() {
  const Motion motion = ParseBvh(BaseBvh(), "base.bvh");
  FeatureClip base;
  base.header.skeleton = motion.skeleton;
  base.header.frame_time = motion.frame_time;
  base.header.rig = DetectFeatureRig(motion);
  base.poses = PosesOf(motion, base.header.rig);
  std::vector<std::pair<std::string, FeatureClip>> mutants = {{"base", base}};
  auto edit = [&](const std::string& name, const std::function<void(FeatureClip&)>& change) {
    FeatureClip clip = base;
    change(clip);
    mutants.emplace_back(name, clip);
  };
  auto& joints = base.header.skeleton.joints;
  for (size_t j = 0; j < joints.size(); ++j) {
    const std::string at = "joint " + std::to_string(j) + " ";
    for (const char* name :
         {"", "Hips", "LeftLeg", "a\nb", "ends{", " lead", "trail ", "x\ty", "tab\t", "\xC3\xA9"}) {
      edit(at + "name '" + name + "'",
           [&](FeatureClip& c) { c.header.skeleton.joints[j].name = name; });
    }
    edit(at + "7 channels", [&](FeatureClip& c) {
      auto& ch = c.header.skeleton.joints[j].channels;
      ch = {{false, 0}, {false, 1}, {false, 2}, {true, 0}, {true, 1}, {true, 2}, {true, 0}};
    });
    edit(at + "repeated channel", [&](FeatureClip& c) {
      c.header.skeleton.joints[j].channels = {{true, 1}, {true, 1}};
    });
    edit(at + "no channels", [&](FeatureClip& c) { c.header.skeleton.joints[j].channels.clear(); });
    edit(at + "offset 1e39",
         [&](FeatureClip& c) { c.header.skeleton.joints[j].offset.x() = 1e39; });
    edit(at + "offset 1e30",
         [&](FeatureClip& c) { c.header.skeleton.joints[j].offset.y() = 1e30; });
  }
  for (float value : {FLT_MAX, -FLT_MAX, 1e30f, 1e-40f, -0.0f}) {
    edit("poses " + std::to_string(value), [&](FeatureClip& c) { c.poses(3, 5) = value; });
    edit("trajectory " + std::to_string(value), [&](FeatureClip& c) { c.poses(3, 0) = value; });
  }
  return mutants;
}

TEST(RoundTripProperty, EveryAcceptedStreamMutantReadsBackAfterFeat2bvhAndFill) {
  Outcome outcome;
  int read_back = 0;
  for (const auto& [name, clip] : StreamMutants()) {
    std::string stream;
    if (!Try(
            name + " write stream", [&] { stream = FormatFeatureStream(clip); }, &outcome)) {
      continue;
    }
    FeatureClip read;
    try {
      read = ParseFeatureStream(stream, name);
    } catch (const Error& e) {
      ADD_FAILURE() << name << ": the stream writer wrote what the reader refuses: " << e.what();
      continue;
    }
    ++read_back;
    std::string bvh;
    if (Try(
            name + " feat2bvh",
            [&] {
              bvh = FormatBvh(
                  MotionOfPoses(read.poses, read.header.skeleton, read.header.frame_time));
            },
            &outcome)) {
      Motion motion;
      ASSERT_NO_THROW(motion = ParseBvh(bvh, "feat2bvh.bvh")) << name;
      EXPECT_TRUE(motion.skeleton == read.header.skeleton) << name;
    }
    FeatureClip filled = read;
    if (Try(
            name + " fill",
            [&] {
              FillPoses(&filled.poses, 30.0, ValidateGaps({Gap{10, 14}}, 24),
                        InterpolationFiller());
              stream = FormatFeatureStream(filled);
            },
            &outcome)) {
      EXPECT_NO_THROW(ParseFeatureStream(stream, "filled.feat")) << name;
    }
  }
  EXPECT_GT(read_back, 5);
  EXPECT_GT(outcome.refused, 20);  // the invalid skeletons are refused by the writer
}

}  // namespace
}  // namespace silk
