// Animator control without OpenCL: --key parsing and validation, the known-mask
// input rows, keys and a given root path through FillPoses, AlignedRootPath, foot contacts and
// LockFeet on synthetic poses, the --keys mid key index.

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "dataio/features.h"
#include "lib/eval/metrics.h"
#include "lib/train/corpus.h"
#include "lib/util/error.h"
#include "lib/windows/contacts.h"
#include "lib/fill/fill_clip.h"
#include "lib/windows/gaps.h"
#include "lib/windows/layout.h"

namespace silk {
namespace {

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(ControlKeys, ParseAndValidate) {
  EXPECT_EQ(ParseKeyList("110,120"), (std::vector<int>{110, 120}));
  EXPECT_EQ(ParseKeyList("7"), (std::vector<int>{7}));
  EXPECT_NE(ErrorOf([] { ParseKeyList("11x"); }).find("expected frame numbers"), std::string::npos);
  EXPECT_NE(ErrorOf([] { ParseKeyList("1,,2"); }), "");
  EXPECT_NE(ErrorOf([] { ParseKeyList("-3"); }), "");
  const std::vector<Gap> gaps{{100, 130}, {200, 240}};
  EXPECT_EQ(ValidateKeys({220, 115}, gaps), (std::vector<int>{115, 220}));
  EXPECT_EQ(ErrorOf([&] { ValidateKeys({100}, gaps); }),
            "--key 100 is a keyframe of gap 100:130 already: a key inside it is one of frames "
            "101..129");
  EXPECT_NE(ErrorOf([&] { ValidateKeys({130}, gaps); }).find("keyframe of gap 100:130"),
            std::string::npos);
  EXPECT_EQ(ErrorOf([&] { ValidateKeys({150}, gaps); }),
            "--key 150 is not inside a gap: a key must be one of the generated frames (101..129, "
            "201..239)");
  EXPECT_EQ(ErrorOf([&] { ValidateKeys({115, 115}, gaps); }), "--key 115 is given twice");
}

TEST(ControlMask, InputRowsByWhatIsKnown) {
  const int joints = 1;  // pose 13, input 26, + 3 mask + 4 given-root columns
  DataOptions options;
  options.known_mask = true;
  ASSERT_EQ(InputValueCount(joints, options), 26);
  ASSERT_EQ(InputFeatureCount(joints, options), 33);
  Normalisation norm;
  norm.input_mean.assign(26, 1.0);
  norm.input_std.assign(26, 2.0);
  ExtendNormalisationForMask(joints, options, &norm);
  ASSERT_EQ(norm.input_mean.size(), 33u);
  EXPECT_EQ(norm.input_mean[27], 0.0);
  EXPECT_EQ(norm.input_std[28], static_cast<double>(static_cast<float>(1.0 / kMaskInputScale)));
  EXPECT_EQ(norm.input_mean[29], 1.0);  // the trajectory's statistics
  EXPECT_EQ(norm.input_std[32], 2.0);
  std::vector<double> raw(26, 5.0);  // (5 - 1) / 2 = 2 once normalised
  std::vector<float> row(33, -7.0f);
  const float on = static_cast<float>(1.0 / norm.input_std[28]);  // about kMaskInputScale
  auto expect = [&](RowKnown known, int given, std::vector<float> mask, float root) {
    WriteInputRow(raw.data(), known, joints, norm, options, row.data());
    for (int c = 0; c < 26; ++c) EXPECT_EQ(row[c], c < given ? 2.0f : 0.0f) << c;
    for (int m = 0; m < 3; ++m) EXPECT_EQ(row[26 + m], mask[m]) << m;
    for (int c = 0; c < 4; ++c) EXPECT_EQ(row[29 + c], root) << c;
  };
  expect(RowKnown::kAll, 26, {on, on, on}, 0);
  expect(RowKnown::kKey, 13, {on, on, 0}, 0);
  expect(RowKnown::kRootOnly, 0, {on, 0, 0}, 2.0f);
  expect(RowKnown::kNone, 0, {0, 0, 0}, 0);
  // Without the mask a key is refused; the default layout has no mask key at all.
  DataOptions plain;
  Normalisation plain_norm{std::vector<double>(26, 1.0), std::vector<double>(26, 2.0), {}, {}};
  EXPECT_NE(ErrorOf([&] {
              WriteInputRow(raw.data(), RowKnown::kKey, joints, plain_norm, plain, row.data());
            }).find("no known-mask inputs"),
            std::string::npos);
  Skeleton skeleton;
  skeleton.joints.push_back(Joint{});
  skeleton.joints[0].name = "Hips";
  skeleton.joints[0].parent = -1;
  EXPECT_FALSE(FeatureLayoutJson(skeleton, FeatureRig{}, plain).contains("known_mask"));
  EXPECT_EQ(FeatureLayoutJson(skeleton, FeatureRig{}, options).at("d_in"), 33);
  options.fill = MissingFill::kSlerp;
  EXPECT_NE(ErrorOf([&] { CheckDataOptions(options); }).find("--fill zeros"), std::string::npos);
}

// A clip of one joint (pose 13 values) walking along +X and turning, heights varying.
PoseMatrix WalkingPoses(int frames) {
  PoseMatrix poses(frames, PoseSize(1));
  for (int f = 0; f < frames; ++f) {
    const double theta = 0.01 * f;
    poses.row(f) << 3.0 * f, 0.5 * f, std::cos(theta), std::sin(theta), 0.1 * f, 90 + f % 7, 0.2, 1,
        0, 0, 0, 1, 0;
  }
  return poses;
}

TEST(ControlFill, KeysAreBitExactAndInterpolationGoesThroughThem) {
  PoseMatrix poses = WalkingPoses(60);
  poses(25, 5) = 123.456789;  // a key unlike its neighbours
  const PoseMatrix original = poses;
  FillControl control;
  control.keys = {25};
  FillPoses(&poses, 30.0, {Gap{15, 40}}, InterpolationFiller(), control);
  for (int c = 0; c < poses.cols(); ++c) EXPECT_EQ(poses(25, c), original(25, c));
  // Frames 16..24 interpolate frames 15 and 25; 26..39 frames 25 and 40.
  const PoseMatrix first = InterpolatePoses(original.row(15).data(), original.row(25).data(), 1, 9);
  const PoseMatrix second =
      InterpolatePoses(original.row(25).data(), original.row(40).data(), 1, 14);
  for (int c = 0; c < poses.cols(); ++c) {
    EXPECT_NEAR(poses(20, c), first(4, c), 1e-12);
    EXPECT_NEAR(poses(30, c), second(4, c), 1e-12);
  }
  EXPECT_GT(poses(20, 5), 100.0);  // pulled towards the key
}

TEST(ControlFill, GivenRootPathIsTheInputs) {
  PoseMatrix poses = WalkingPoses(60);
  const PoseMatrix original = poses;
  FillControl control;
  control.root = true;
  FillPoses(&poses, 30.0, {Gap{15, 40}}, InterpolationFiller(), control);
  for (int f = 16; f < 40; ++f)
    for (int c = 0; c < 4; ++c) EXPECT_EQ(poses(f, c), original(f, c)) << f;
  // From another clip: moved so that its frame a is the clip's frame a.
  PoseMatrix other = WalkingPoses(60);
  for (int f = 0; f < 60; ++f) other(f, 0) += 1000;  // elsewhere, same shape
  const PoseMatrix path = AlignedRootPath(original, other, {Gap{15, 40}});
  for (int f = 16; f < 40; ++f)
    for (int c = 0; c < 4; ++c) EXPECT_NEAR(path(f, c), original(f, c), 1e-9) << f;
  EXPECT_NE(ErrorOf([&] {
              AlignedRootPath(original, WalkingPoses(30), {Gap{15, 40}});
            }).find("needs frames up to 40"),
            std::string::npos);
}

// A given facing is pinned where the path's pelvis is upright enough for a facing to be defined
// (FacingDefined); on frames where it lies on its back, only the ground position is pinned and
// the filler's facing stands.
TEST(ControlFill, GivenFacingIsPinnedOnlyWhereItIsDefined) {
  FeatureRig rig;
  rig.pelvis = 0;
  rig.forward = ForwardAxis{0, 1};  // local +X; WalkingPoses' pelvis frame is the identity
  PoseMatrix poses = WalkingPoses(60);
  for (int f = 20; f < 30; ++f) {
    poses(f, 2) = std::cos(1.0), poses(f, 3) = std::sin(1.0);  // a turn interpolation lacks
    // The pelvis turned 90 degrees about Z: local +X points up (lying on its back).
    for (int c = 0; c < 6; ++c) poses(f, 7 + c) = std::vector<double>{0, 1, 0, -1, 0, 0}[c];
  }
  const PoseMatrix original = poses;
  const std::vector<char> defined = FacingDefinedFrames(original, rig);
  for (int f = 0; f < 60; ++f) EXPECT_EQ(defined[f], f >= 20 && f < 30 ? 0 : 1) << f;
  PoseMatrix interpolated = original;
  FillPoses(&interpolated, 30.0, {Gap{15, 40}}, InterpolationFiller(), FillControl());
  FillControl control;
  control.root = true;
  control.root_facing_defined = defined;
  FillPoses(&poses, 30.0, {Gap{15, 40}}, InterpolationFiller(), control);
  for (int f = 16; f < 40; ++f) {
    EXPECT_EQ(poses(f, 0), original(f, 0)) << f;
    EXPECT_EQ(poses(f, 1), original(f, 1)) << f;
    const PoseMatrix& facing = f >= 20 && f < 30 ? interpolated : original;
    EXPECT_EQ(poses(f, 2), facing(f, 2)) << f;
    EXPECT_EQ(poses(f, 3), facing(f, 3)) << f;
  }
  EXPECT_NE(interpolated(25, 3), original(25, 3));
}

TEST(ControlFill, FacingIsDefinedUpTo30DegreesFromTheVertical) {
  FeatureRig rig;
  rig.pelvis = 0;
  rig.forward = ForwardAxis{1, 1};  // local +Y
  PoseMatrix pose = WalkingPoses(1);
  // The pelvis turned by `tilt` about Z: local +Y at `tilt` from the vertical.
  auto defined_at = [&](double degrees) {
    const double t = degrees * 3.14159265358979323846 / 180.0;
    const std::vector<double> six{std::cos(t), std::sin(t), 0, -std::sin(t), std::cos(t), 0};
    for (int c = 0; c < 6; ++c) pose(0, 7 + c) = six[c];
    return FacingDefined(pose.row(0).data(), 1, rig);
  };
  EXPECT_FALSE(defined_at(0));  // upright +Y: the forward axis is vertical
  EXPECT_FALSE(defined_at(29));
  EXPECT_TRUE(defined_at(31));
  EXPECT_TRUE(defined_at(90));
  EXPECT_TRUE(defined_at(149));
  EXPECT_FALSE(defined_at(151));
}

TEST(ControlContacts, HeightAndSpeed) {
  ContactThresholds t;
  std::vector<Vec3> p{{0, 2, 0}, {0.5, 2, 0}, {3, 2, 0}, {3.2, 30, 0}, {3.3, 5, 0}};
  const std::vector<char> c = DetectContacts(p, t);
  EXPECT_EQ(c, (std::vector<char>{1, 1, 0, 0, 1}));
  EXPECT_EQ(KeyIndexOf(5), 2);    // gap a = 9 .. b = 15: the key at frame 12 = context + 2
  EXPECT_EQ(KeyIndexOf(30), 14);  // a = 9, b = 40: frame 24
}

TEST(ControlFootLock, PinsASlidingPlantedFoot) {
  // Two joints: a root and a "foot" (joint 1), the character standing still facing +X; in the
  // generated frames the foot slides 0.5 per frame on the ground (a contact by speed and
  // height) and is lifted from frame 30 on.
  const int frames = 50;
  PoseMatrix poses = PoseMatrix::Zero(frames, PoseSize(2));
  for (int f = 0; f < frames; ++f) {
    poses(f, 2) = 1.0;         // cos θ
    poses(f, 4 + 1) = 90;      // root height
    poses(f, 4 + 3 + 0) = 10;  // foot x in root space
    poses(f, 4 + 3 + 1) = 3;   // foot height
    poses(f, 10 + 0) = poses(f, 10 + 3) = poses(f, 10 + 6) = poses(f, 10 + 9) = 1.0;
  }
  PoseFiller sliding = [](const std::vector<GapWindow>& windows, std::vector<PoseMatrix>* out) {
    const GapWindow& w = windows[0];
    PoseMatrix rows(w.gap.missing(), w.poses.cols());
    for (int m = 0; m < rows.rows(); ++m) {
      rows.row(m) = w.poses.row(w.anchor_row());
      const int frame = w.gap.a + 1 + m;
      rows(m, 7) += 0.5 * (m + 1);
      if (frame >= 30) rows(m, 8) = 40;  // lifted
    }
    (*out)[0] = rows;
  };
  PoseMatrix plain = poses, locked = poses;
  FillPoses(&plain, 30.0, {Gap{15, 40}}, sliding);
  FillControl control;
  control.feet = {1};
  control.parents = {-1, 0};
  FillPoses(&locked, 30.0, {Gap{15, 40}}, sliding, control);
  // Frames 16..29 are planted: pinned to frame 15's foot (x = 10); the unlocked one slides.
  for (int f = 16; f < 30; ++f) {
    EXPECT_NEAR(WorldJointPosition(locked.row(f).data(), 2, 1).x(), 10.0, 1e-12) << f;
    EXPECT_GT(WorldJointPosition(plain.row(f).data(), 2, 1).x(), 10.0) << f;
  }
  // Easing out: the first lifted frames move part of the way, later ones not at all.
  const double d30 = locked(30, 7) - plain(30, 7);
  const double d33 = locked(33, 7) - plain(33, 7);
  EXPECT_LT(d30, 0);
  EXPECT_LT(std::abs(d33), std::abs(d30));
  EXPECT_EQ(locked(36, 7), plain(36, 7));
  // Known frames never move.
  for (int c = 0; c < locked.cols(); ++c) {
    EXPECT_EQ(locked(15, c), poses(15, c));
    EXPECT_EQ(locked(40, c), poses(40, c));
  }
}

TEST(ControlTraining, WindowControlDraws) {
  // A function of (seed, step): the same twice, another step differs.
  const std::vector<WindowControl> a = DrawWindowControls(1, 100, 64, 20, 0.3, 0.3);
  const std::vector<WindowControl> b = DrawWindowControls(1, 100, 64, 20, 0.3, 0.3);
  ASSERT_EQ(a.size(), 64u);
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].keys, b[i].keys);
    EXPECT_EQ(a[i].root, b[i].root);
  }
  int keyed = 0, rooted = 0, windows = 0, key_counts[4] = {0, 0, 0, 0};
  bool differs = false;
  for (int step = 1; step <= 200; ++step) {
    const std::vector<WindowControl> c = DrawWindowControls(7, step, 64, 5, 0.3, 0.2);
    const std::vector<WindowControl> d = DrawWindowControls(7, step + 1000, 64, 5, 0.3, 0.2);
    for (size_t i = 0; i < c.size(); ++i) {
      ++windows;
      differs |= c[i].keys != d[i].keys || c[i].root != d[i].root;
      rooted += c[i].root;
      if (c[i].keys.empty()) continue;
      ++keyed;
      ASSERT_LE(c[i].keys.size(), 3u);
      ++key_counts[c[i].keys.size()];
      for (size_t k = 0; k < c[i].keys.size(); ++k) {
        EXPECT_GE(c[i].keys[k], 0);
        EXPECT_LT(c[i].keys[k], 5);
        if (k > 0) {
          EXPECT_LT(c[i].keys[k - 1], c[i].keys[k]);  // sorted, distinct
        }
      }
    }
  }
  EXPECT_TRUE(differs);
  // 12,800 windows: the probabilities within 2 percentage points, 1-3 keys about equally often.
  EXPECT_NEAR(static_cast<double>(keyed) / windows, 0.3, 0.02);
  EXPECT_NEAR(static_cast<double>(rooted) / windows, 0.2, 0.02);
  for (int n = 1; n <= 3; ++n)
    EXPECT_NEAR(key_counts[n] / static_cast<double>(keyed), 1.0 / 3, 0.04);
  // Probability 0: nothing given.
  for (const WindowControl& c : DrawWindowControls(3, 5, 64, 30, 0.0, 0.0)) {
    EXPECT_TRUE(c.keys.empty());
    EXPECT_FALSE(c.root);
  }
}

}  // namespace
}  // namespace silk
