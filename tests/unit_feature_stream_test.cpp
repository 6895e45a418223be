// The feature stream format (dataio/feature_stream.h): header round trip, frame-by-frame
// streaming, exact bytes of the preamble, and every malformed input as a silk::Error.

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>

#include "dataio/feature_stream.h"
#include "lib/util/error.h"

namespace silk {
namespace {

FeatureStreamHeader TestHeader() {
  FeatureStreamHeader h;
  Joint root;
  root.name = "joint_Root";
  root.channels = {{false, 0}, {false, 1}, {false, 2}, {true, 2}, {true, 0}, {true, 1}};
  Joint hips;
  hips.name = "Hips";
  hips.parent = 0;
  hips.offset = Vec3(0.1, 97.123456789012, -0.3);
  hips.channels = {{true, 2}, {true, 1}, {true, 0}};
  Joint head;
  head.name = "Head";
  head.parent = 1;
  head.offset = Vec3(0, 1.0 / 3.0, 0);
  head.end_site = Vec3(0, 10.5, 1e-7);
  h.skeleton.joints = {root, hips, head};
  h.frame_time = 1.0 / 30.0;
  h.rig.pelvis = 1;
  h.rig.forward.axis = 1;
  h.rig.forward.sign = -1;
  return h;
}

std::vector<double> Frame(int f, int size) {
  std::vector<double> v(size);
  for (int i = 0; i < size; ++i) v[i] = std::sin(0.37 * i + f) * (i < 2 ? 1234.5 : 1.0);
  return v;
}

std::string Stream(const FeatureStreamHeader& header, int frames) {
  std::ostringstream out;
  FeatureStreamWriter writer(out, header);
  for (int f = 0; f < frames; ++f) writer.WriteFrame(Frame(f, PoseSize(3)).data());
  EXPECT_EQ(writer.frames_written(), frames);
  return out.str();
}

TEST(FeatureStream, HeaderRoundTripsExactly) {
  FeatureStreamHeader h = TestHeader();
  h.frame_count = 17;
  FeatureStreamHeader back = FeatureStreamHeaderOfJson(FeatureStreamHeaderJson(h), "x");
  EXPECT_TRUE(back.skeleton == h.skeleton);
  for (int j = 0; j < 3; ++j) {
    EXPECT_EQ(back.skeleton.joints[j].name, h.skeleton.joints[j].name);
    EXPECT_EQ(back.skeleton.joints[j].offset, h.skeleton.joints[j].offset);  // bit-exact
    EXPECT_EQ(back.skeleton.joints[j].end_site.has_value(),
              h.skeleton.joints[j].end_site.has_value());
  }
  EXPECT_EQ(*back.skeleton.joints[2].end_site, *h.skeleton.joints[2].end_site);
  EXPECT_EQ(back.skeleton.rotation_order(0), (std::vector<int>{2, 0, 1}));
  EXPECT_EQ(back.frame_time, h.frame_time);
  EXPECT_EQ(back.frame_count, 17);
  EXPECT_EQ(back.rig.pelvis, 1);
  EXPECT_EQ(back.rig.forward.axis, 1);
  EXPECT_EQ(back.rig.forward.sign, -1);
}

TEST(FeatureStream, PreambleBytes) {
  std::string bytes = Stream(TestHeader(), 2);
  ASSERT_GT(bytes.size(), 16u);
  EXPECT_EQ(bytes.substr(0, 8), "SILKFEAT");
  EXPECT_EQ(std::string(bytes.data() + 8, 4), std::string("\x01\0\0\0", 4));
  uint32_t length = 0;
  for (int i = 0; i < 4; ++i) length |= uint32_t(uint8_t(bytes[12 + i])) << (8 * i);
  EXPECT_EQ(bytes[16], '{');
  EXPECT_EQ(bytes[16 + length - 1], '}');
  EXPECT_EQ(bytes.size(), 16 + length + 2 * 4 * PoseSize(3));
  // The first value of frame 0 as little-endian float32.
  float first = static_cast<float>(Frame(0, PoseSize(3))[0]);
  uint32_t bits;
  std::memcpy(&bits, &first, 4);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(uint8_t(bytes[16 + length + i]), (bits >> (8 * i)) & 0xff);
}

TEST(FeatureStream, StreamsFrameByFrameWithoutACount) {
  std::string bytes = Stream(TestHeader(), 5);  // frame_count -1
  std::istringstream in(bytes);
  FeatureStreamReader reader(in, "pipe");
  EXPECT_EQ(reader.header().frame_count, -1);
  std::vector<double> pose(reader.pose_size());
  int f = 0;
  while (reader.ReadFrame(pose.data())) {
    std::vector<double> expected = Frame(f, PoseSize(3));
    for (int i = 0; i < reader.pose_size(); ++i) {
      EXPECT_EQ(pose[i], static_cast<double>(static_cast<float>(expected[i])));
    }
    ++f;
  }
  EXPECT_EQ(f, 5);
  EXPECT_EQ(reader.frames_read(), 5);
}

TEST(FeatureStream, WholeClipRoundTrip) {
  FeatureClip clip;
  clip.header = TestHeader();
  clip.poses = PoseMatrix::Random(7, PoseSize(3)) * 300.0;
  FeatureClip back = ParseFeatureStream(FormatFeatureStream(clip), "mem");
  EXPECT_EQ(back.header.frame_count, 7);
  ASSERT_EQ(back.poses.rows(), 7);
  EXPECT_EQ(back.poses, clip.poses.cast<float>().cast<double>());
  EXPECT_TRUE(LooksLikeFeatureStream(FormatFeatureStream(clip)));
  EXPECT_FALSE(LooksLikeFeatureStream("HIERARCHY\nROOT Hips"));
}

void ExpectError(const std::string& bytes, const std::string& fragment) {
  try {
    ParseFeatureStream(bytes, "bad.feat");
    FAIL() << "no error; expected one containing '" << fragment << "'";
  } catch (const Error& e) {
    std::string what = e.what();
    EXPECT_NE(what.find("bad.feat"), std::string::npos) << what;
    EXPECT_NE(what.find(fragment), std::string::npos) << what;
    EXPECT_EQ(what.find('\n'), std::string::npos) << what;
  }
}

TEST(FeatureStream, MalformedInputIsAClearError) {
  FeatureClip clip;
  clip.header = TestHeader();
  clip.poses = PoseMatrix::Random(3, PoseSize(3));
  const std::string good = FormatFeatureStream(clip);
  ExpectError("", "magic");
  ExpectError("garbage garbage garbage", "magic");
  std::string version = good;
  version[8] = 2;
  ExpectError(version, "version 2");
  ExpectError(good.substr(0, 12), "preamble");
  ExpectError(good.substr(0, 40), "header");
  ExpectError(good.substr(0, good.size() - 5), "truncated inside frame 2");
  ExpectError(good.substr(0, good.size() - 4 * PoseSize(3)), "2 of the 3 frames");
  ExpectError(good + std::string(4 * PoseSize(3), '\0'), "more than the 3 frames");
  // A NaN in frame 1.
  std::string nan = good;
  const float bad = std::numeric_limits<float>::quiet_NaN();
  std::memcpy(nan.data() + good.size() - 2 * 4 * PoseSize(3) + 8, &bad, 4);
  ExpectError(nan, "frame 1 value 2 is not a finite number");
  // A header that is not JSON, and one for another layout.
  std::string json = FeatureStreamHeaderJson(clip.header);
  auto with_header = [&](const std::string& text) {
    std::string b = good.substr(0, 12);
    for (int i = 0; i < 4; ++i) b.push_back(char((text.size() >> (8 * i)) & 0xff));
    return b + text;
  };
  ExpectError(with_header("{not json"), "not valid JSON");
  std::string other = json;
  other.replace(other.find("\"pose_size\":31"), 14, "\"pose_size\":30");
  ExpectError(with_header(other), "layout");
  std::string no_rig = json;
  no_rig.replace(no_rig.find("\"rig\""), 5, "\"gir\"");
  ExpectError(with_header(no_rig), "malformed");
}

}  // namespace
}  // namespace silk
