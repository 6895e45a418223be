// BVH reader and writer on small hand-written files: layout variants, round trips, every
// malformed case (the error names the line), and the writer's formatting rules.

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "dataio/bvh.h"
#include "dataio/fk.h"
#include "lib/util/atomic_file.h"
#include "lib/util/error.h"

namespace silk {
namespace {

// Root with 6 channels (ZYX), a child with 3, a grandchild with an End Site; 2 frames.
const char kSimple[] =
    "HIERARCHY\n"
    "ROOT Hips\n"
    "{\n"
    "\tOFFSET 1.5 2 -3\n"
    "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n"
    "\tJOINT Spine\n"
    "\t{\n"
    "\t\tOFFSET 0 10 0\n"
    "\t\tCHANNELS 3 Zrotation Yrotation Xrotation\n"
    "\t\tJOINT Head\n"
    "\t\t{\n"
    "\t\t\tOFFSET 0 5 0\n"
    "\t\t\tCHANNELS 3 Zrotation Xrotation Yrotation\n"
    "\t\t\tEnd Site\n"
    "\t\t\t{\n"
    "\t\t\t\tOFFSET 0 2 0\n"
    "\t\t\t}\n"
    "\t\t}\n"
    "\t}\n"
    "}\n"
    "MOTION\n"
    "Frames: 2\n"
    "Frame Time: 0.033333\n"
    "1 2 3 10 20 30 0 0 90 -5 6.5 7\n"
    "4 5 6 -10 -20 -30 1e-3 0 -90 1 2 3\n";

std::string Replace(std::string text, const std::string& from, const std::string& to) {
  const size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

std::string ReplaceAll(std::string text, const std::string& from, const std::string& to) {
  size_t at = 0;
  while ((at = text.find(from, at)) != std::string::npos) {
    text.replace(at, from.size(), to);
    at += to.size();
  }
  return text;
}

void ExpectSimple(const Motion& m) {
  ASSERT_EQ(m.skeleton.joint_count(), 3);
  EXPECT_EQ(m.skeleton.joints[0].name, "Hips");
  EXPECT_EQ(m.skeleton.joints[1].parent, 0);
  EXPECT_EQ(m.skeleton.joints[2].parent, 1);
  EXPECT_EQ(m.skeleton.joints[0].offset, Eigen::Vector3d(1.5, 2, -3));
  EXPECT_EQ(m.skeleton.rotation_order(0), (std::vector<int>{2, 1, 0}));
  EXPECT_EQ(m.skeleton.rotation_order(2), (std::vector<int>{2, 0, 1}));
  EXPECT_FALSE(m.skeleton.joints[1].end_site.has_value());
  ASSERT_TRUE(m.skeleton.joints[2].end_site.has_value());
  EXPECT_EQ(*m.skeleton.joints[2].end_site, Eigen::Vector3d(0, 2, 0));
  EXPECT_EQ(m.frame_count, 2);
  EXPECT_DOUBLE_EQ(m.frame_time, 0.033333);
  ASSERT_EQ(m.values.size(), 24u);
  EXPECT_DOUBLE_EQ(m.frame(0)[11], 7.0);
  EXPECT_DOUBLE_EQ(m.frame(1)[6], 0.001);
  EXPECT_DOUBLE_EQ(m.frame(1)[8], -90.0);
}

// The message of the silk::Error that parsing `text` throws ("" if none).
std::string ParseError(const std::string& text) {
  try {
    ParseBvh(text, "test.bvh");
  } catch (const Error& error) {
    return error.what();
  }
  return "";
}

TEST(BvhParse, Simple) { ExpectSimple(ParseBvh(kSimple, "simple.bvh")); }

TEST(BvhParse, CrlfSpacesAndNoFinalNewline) {
  std::string text = ReplaceAll(kSimple, "\n", "\r\n");
  text = ReplaceAll(text, "\t", "  ");
  text.resize(text.size() - 2);  // no final newline
  ExpectSimple(ParseBvh(text, "crlf.bvh"));
  // Trailing spaces on motion lines (LaFAN1) and a TAB after the colons (Bandai Namco).
  std::string tabs = Replace(kSimple, "Frames: 2", "Frames:\t2");
  tabs = Replace(tabs, "Frame Time: 0.033333", "Frame Time:\t0.033333");
  tabs = Replace(tabs, "-5 6.5 7\n", "-5 6.5 7 \r\n");
  ExpectSimple(ParseBvh(tabs, "tabs.bvh"));
  // No space at all after the colon, a BOM and blank lines after the motion.
  std::string tight = "\xEF\xBB\xBF" + Replace(kSimple, "Frames: 2", "Frames:2") + "\n\n  \n";
  ExpectSimple(ParseBvh(tight, "tight.bvh"));
  EXPECT_TRUE(LooksLikeBvh(tight));
  EXPECT_TRUE(LooksLikeBvh("  \r\nHIERARCHY"));
  EXPECT_FALSE(LooksLikeBvh("SILKFEAT"));
}

TEST(BvhParse, PositionsOnNonRootSixChannelsAndSeveralRoots) {
  const char text[] =
      "HIERARCHY\n"
      "ROOT A\n"
      "{\n"
      "  OFFSET 0 0 0\n"
      "  CHANNELS 1 Yrotation\n"
      "  JOINT B\n"
      "  {\n"
      "    OFFSET 1 0 0\n"
      "    CHANNELS 6 Zrotation Xposition Xrotation Yposition Yrotation Zposition\n"
      "    End Site\n"
      "    {\n"
      "      OFFSET 0 0 1\n"
      "    }\n"
      "  }\n"
      "  JOINT C\n"
      "  {\n"
      "    OFFSET 0 3 0\n"
      "    CHANNELS 0\n"
      "  }\n"
      "}\n"
      "ROOT Prop {\n"
      "  OFFSET 9 9 9\n"
      "  CHANNELS 2 Xposition Zrotation\n"
      "}\n"
      "MOTION\n"
      "Frames: 1\n"
      "Frame Time: 0.0333333\n"
      "90 0 7 0 8 0 9 4 0\n";
  const Motion m = ParseBvh(text, "roots.bvh");
  ASSERT_EQ(m.skeleton.joint_count(), 4);
  EXPECT_EQ(m.skeleton.joints[2].name, "C");
  EXPECT_EQ(m.skeleton.joints[2].parent, 0);
  EXPECT_EQ(m.skeleton.joints[3].parent, -1);
  EXPECT_EQ(m.skeleton.channel_offsets(), (std::vector<int>{0, 1, 7, 7}));
  EXPECT_EQ(m.skeleton.rotation_order(1), (std::vector<int>{2, 0, 1}));
  EXPECT_EQ(m.skeleton.joints[1].channels[1].is_rotation, false);
  EXPECT_EQ(m.skeleton.joints[1].channels[1].axis, 0);
  // FK: A yaws 90 about Y; B's local translation = (7, 8, 9) from its position channels.
  const GlobalPose pose = GlobalPoseOf(m, 0);
  EXPECT_LT((pose.position[1] - Vec3(9, 8, -7)).norm(), 1e-12);
  EXPECT_LT((pose.position[2] - Vec3(0, 3, 0)).norm(), 1e-12);
  EXPECT_LT((pose.position[3] - Vec3(4, 9, 9)).norm(), 1e-12);
  // Round trip keeps the layout, including the second root and the empty CHANNELS.
  const Motion back = ParseBvh(FormatBvh(m), "back.bvh");
  EXPECT_TRUE(back.skeleton == m.skeleton);
  EXPECT_EQ(back.values, m.values);
  EXPECT_DOUBLE_EQ(back.frame_time, 0.0333333);
}

TEST(BvhWrite, RoundTripTo1e6) {
  Motion m = ParseBvh(kSimple, "simple.bvh");
  m.values[3] = 123.456789123;
  m.values[4] = -1e-9;  // rounds to -0.000000, written as 0.000000
  m.values[5] = 1.23456789e7;
  m.skeleton.joints[1].offset.x() = 2.5e-8;
  const std::string text = FormatBvh(m);
  const Motion back = ParseBvh(text, "back.bvh");
  EXPECT_TRUE(back.skeleton == m.skeleton);
  ASSERT_EQ(back.values.size(), m.values.size());
  for (size_t i = 0; i < m.values.size(); ++i) EXPECT_NEAR(back.values[i], m.values[i], 5e-7);
  EXPECT_EQ(back.frame_count, m.frame_count);
  EXPECT_DOUBLE_EQ(back.frame_time, m.frame_time);
  // Writing what was read gives the same bytes again.
  EXPECT_EQ(FormatBvh(back), text);
}

TEST(BvhWrite, FormattingRules) {
  Motion m = ParseBvh(kSimple, "simple.bvh");
  m.values[4] = -1e-9;
  m.values[5] = 1.23456789e7;
  m.values[6] = 1e-7;
  const std::string text = FormatBvh(m);
  EXPECT_EQ(text.find('\r'), std::string::npos);
  EXPECT_EQ(text.find("  "), std::string::npos);  // single spaces only
  EXPECT_EQ(text.rfind("HIERARCHY\nROOT Hips\n{\n\tOFFSET 1.500000 2.000000 -3.000000\n\t"
                       "CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n"
                       "\tJOINT Spine\n\t{\n\t\tOFFSET",
                       0),
            0u);
  EXPECT_NE(
      text.find("\t\t\tEnd Site\n\t\t\t{\n\t\t\t\tOFFSET 0.000000 2.000000 0.000000\n\t\t\t}\n"
                "\t\t}\n\t}\n}\nMOTION\nFrames: 2\nFrame Time: 0.033333\n"),
      std::string::npos);
  const size_t motion_values = text.find('\n', text.find("Frame Time:"));
  std::istringstream lines(text.substr(text.find("Frame Time:")));
  std::string line;
  std::getline(lines, line);
  std::getline(lines, line);
  EXPECT_EQ(line,
            "1.000000 2.000000 3.000000 10.000000 0.000000 12345678.900000 0.000000 0.000000 "
            "90.000000 -5.000000 6.500000 7.000000");
  for (const std::string& number : {std::string("e"), std::string("E"), std::string("-0.000000")}) {
    EXPECT_EQ(text.find(number, motion_values), std::string::npos) << number;
  }
  EXPECT_EQ(text.back(), '\n');
  // Frame times get the digits they need to read back exactly, never fewer than 6.
  m.frame_time = 0.0333333;
  EXPECT_NE(FormatBvh(m).find("Frame Time: 0.0333333\n"), std::string::npos);
  m.frame_time = 0.5;
  EXPECT_NE(FormatBvh(m).find("Frame Time: 0.500000\n"), std::string::npos);
  m.frame_time = 1.0 / 30.0;
  EXPECT_DOUBLE_EQ(ParseBvh(FormatBvh(m), "t.bvh").frame_time, 1.0 / 30.0);
  // Values that cannot be written are refused.
  m.values[0] = NAN;
  EXPECT_THROW(FormatBvh(m), Error);
  m.values[0] = 0;
  m.values.pop_back();
  EXPECT_THROW(FormatBvh(m), Error);
}

TEST(BvhWrite, AtomicFile) {
  const std::string path = std::string(SILK_TEST_TMP) + "/unit_bvh_write.bvh";
  const Motion m = ParseBvh(kSimple, "simple.bvh");
  WriteBvhFile(path, m);
  const Motion back = ReadBvhFile(path);
  EXPECT_TRUE(back.skeleton == m.skeleton);
  EXPECT_EQ(back.values, m.values);
  EXPECT_THROW(ReadBvhFile(path + ".missing"), Error);
}

struct BadCase {
  const char* what;
  std::string text;
  int line;              // the line the message must name
  const char* fragment;  // a piece of the message
};

std::vector<BadCase> BadCases() {
  const std::string s = kSimple;
  return {
      {"truncated motion",
       Replace(Replace(s, "Frames: 2", "Frames: 3"), "4 5 6 -10 -20 -30 1e-3 0 -90 1 2 3",
               "4.000000 5.000000 6.000000 -10.00000 -20.00000 -30.00000 0.001000 0.000000 "
               "-90.00000 1.000000 2.000000 3.000000"),
       26, "truncated"},
      {"short line", Replace(s, "-5 6.5 7\n", "-5 6.5\n"), 24, "11 values, expected 12"},
      {"long line", Replace(s, "-5 6.5 7\n", "-5 6.5 7 8\n"), 24, "more than 12"},
      {"nan", Replace(s, "1 2 3 10", "1 nan 3 10"), 24, "not finite"},
      {"inf", Replace(s, "4 5 6", "4 5 -inf"), 25, "not finite"},
      {"non-numeric", Replace(s, "4 5 6", "4 five 6"), 25, "not a number"},
      {"number with junk", Replace(s, "4 5 6", "4 5x 6"), 25, "not a number"},
      {"bad offset", Replace(s, "OFFSET 0 10 0", "OFFSET 0 ten 0"), 8, "not a number"},
      {"short offset", Replace(s, "OFFSET 0 10 0", "OFFSET 0 10"), 8, "OFFSET"},
      {"unclosed brace", Replace(s, "\t}\n}\nMOTION", "\t}\nMOTION"), 20, "unbalanced"},
      {"extra brace", Replace(s, "}\nMOTION", "}\n}\nMOTION"), 21, "without a matching"},
      {"unknown channel",
       Replace(s, "Zrotation Yrotation Xrotation\n\t\tJOINT",
               "Zrotation Wrotation Xrotation\n\t\tJOINT"),
       9, "unknown channel name 'Wrotation'"},
      {"bad channel count",
       Replace(s, "CHANNELS 3 Zrotation Yrotation Xrotation",
               "CHANNELS 7 Zrotation Yrotation Xrotation"),
       9, "bad channel count"},
      {"count above names",
       Replace(s, "CHANNELS 3 Zrotation Yrotation Xrotation",
               "CHANNELS 4 Zrotation Yrotation Xrotation"),
       9, "lists only 3"},
      {"count below names",
       Replace(s, "CHANNELS 3 Zrotation Yrotation Xrotation",
               "CHANNELS 2 Zrotation Yrotation Xrotation"),
       9, "more channel names"},
      {"repeated channel",
       Replace(s, "CHANNELS 3 Zrotation Yrotation Xrotation",
               "CHANNELS 3 Zrotation Zrotation Xrotation"),
       9, "twice"},
      {"zero frames", Replace(s, "Frames: 2", "Frames: 0"), 22, "zero frames"},
      {"negative frames", Replace(s, "Frames: 2", "Frames: -2"), 22, "bad frame count"},
      {"huge frames", Replace(s, "Frames: 2", "Frames: 99999999999999"), 22, "more than the rest"},
      {"absurd frames", Replace(s, "Frames: 2", "Frames: 1000"), 22, "more than the rest"},
      {"missing MOTION", s.substr(0, s.find("MOTION")), 21, "expected MOTION"},
      {"missing Frames", Replace(s, "Frames: 2\n", ""), 22, "Frames:"},
      {"duplicated joint", Replace(s, "JOINT Head", "JOINT Spine"), 10, "duplicated joint name"},
      {"zero frame time", Replace(s, "Frame Time: 0.033333", "Frame Time: 0"), 23, "> 0"},
      {"negative frame time", Replace(s, "Frame Time: 0.033333", "Frame Time: -0.1"), 23, "> 0"},
      {"extra motion lines", s + "1 2 3 4 5 6 7 8 9 10 11 12\n", 26, "beyond Frames"},
      {"no HIERARCHY", Replace(s, "HIERARCHY", "HIERARCH"), 1, "expected HIERARCHY"},
      {"empty", "", 1, "empty file"},
      {"no ROOT", "HIERARCHY\nMOTION\nFrames: 1\n", 2, "MOTION before any ROOT"},
      {"unknown keyword", Replace(s, "\tJOINT Spine", "\tJOINTS Spine"), 6, "unexpected 'JOINTS'"},
      {"no name", Replace(s, "JOINT Head", "JOINT"), 10, "without a name"},
      // Found by fuzz_bvh (tests/fuzz/corpus/bvh/name_ends_in_brace.bvh): the reader took one
      // brace and kept a name that ValidateSkeleton, and so every writer, refuses.
      {"name ending in a brace", Replace(s, "JOINT Head\n\t\t{", "JOINT Head{{"), 10,
       "joint name 'Head{' ends in '{'"},
      {"no OFFSET", Replace(s, "\t\t\tOFFSET 0 5 0\n", ""), 17, "no OFFSET"},
      {"bad End Site", Replace(s, "\t\t\t\tOFFSET 0 2 0", "\t\t\t\tCHANNELS 0"), 16,
       "expected OFFSET in End Site"},
      {"cut in hierarchy", s.substr(0, s.find("\tJOINT Spine") + 12), 6, "end of file"},
  };
}

TEST(BvhParse, MalformedInputNamesTheLine) {
  for (const BadCase& bad : BadCases()) {
    const std::string message = ParseError(bad.text);
    const std::string where = "test.bvh:" + std::to_string(bad.line) + ": ";
    EXPECT_EQ(message.rfind(where, 0), 0u) << bad.what << ": " << message;
    EXPECT_NE(message.find(bad.fragment), std::string::npos) << bad.what << ": " << message;
    EXPECT_EQ(message.find('\n'), std::string::npos) << bad.what;
  }
}

TEST(BvhParse, EveryPrefixAndByteFlipFailsCleanly) {
  // Cut anywhere or with one byte changed, the text either parses or throws a located Error.
  const std::string text = kSimple;
  int parsed = 0;
  for (size_t cut = 0; cut < text.size(); ++cut) {
    const std::string message = ParseError(text.substr(0, cut));
    if (message.empty()) {
      ++parsed;
    } else {
      EXPECT_EQ(message.rfind("test.bvh:", 0), 0u) << cut << ": " << message;
    }
  }
  // Only the cut that drops the final newline leaves a complete file.
  EXPECT_EQ(parsed, 1);
  const char replacements[] = {'x', '{', '}', '\n', ' ', '-', '.', '9', '\0'};
  for (size_t at = 0; at < text.size(); ++at) {
    for (char c : replacements) {
      std::string flipped = text;
      flipped[at] = c;
      const std::string message = ParseError(flipped);
      if (!message.empty()) {
        EXPECT_EQ(message.rfind("test.bvh:", 0), 0u) << at << ": " << message;
      }
    }
  }
}

TEST(BvhParse, CrlfErrorsCountLinesTheSame) {
  const std::string crlf = ReplaceAll(Replace(kSimple, "4 5 6", "4 x 6"), "\n", "\r\n");
  const std::string message = ParseError(crlf);
  EXPECT_EQ(message.rfind("test.bvh:25: ", 0), 0u) << message;
}

TEST(BvhParse, ExampleFixture) {
  // tests/data/example.bvh: the first 300 frames of LaFAN1 walk4_subject1 (CRLF kept).
  const Motion m = ReadBvhFile(std::string(SILK_SOURCE_DIR) + "/tests/data/example.bvh");
  EXPECT_EQ(m.frame_count, 300);
  EXPECT_EQ(m.skeleton.channel_count(), 69);
  std::vector<int> parents;
  for (const Joint& joint : m.skeleton.joints) parents.push_back(joint.parent);
  EXPECT_EQ(parents, (std::vector<int>{-1, 0,  1,  2,  3,  0,  5,  6,  7,  0,  9,
                                       10, 11, 12, 11, 14, 15, 16, 11, 18, 19, 20}));
  EXPECT_EQ(m.skeleton.joints[13].name, "Head");
  EXPECT_TRUE(m.skeleton.joints[13].end_site.has_value());
  EXPECT_DOUBLE_EQ(m.frame(0)[0], -287.536011);
  EXPECT_DOUBLE_EQ(m.frame(0)[68], -9.533547);
  EXPECT_DOUBLE_EQ(m.frame_time, 0.033333);
  // A 6-decimal source survives format -> parse exactly.
  const Motion back = ParseBvh(FormatBvh(m), "example-formatted.bvh");
  EXPECT_TRUE(back.skeleton == m.skeleton);
  EXPECT_EQ(back.values, m.values);
}

}  // namespace
}  // namespace silk
