// Gap parsing and validation, pose windows, the interpolation baselines and the model seam
// (lib/windows/gaps.h) on hand-built motions and the LaFAN1 fixture tests/data/example.bvh.

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "dataio/bvh.h"
#include "dataio/features.h"
#include "dataio/fk.h"
#include "dataio/ik.h"
#include "dataio/rotation.h"
#include "lib/util/error.h"
#include "lib/fill/fill_clip.h"
#include "lib/windows/gaps.h"

namespace silk {
namespace {

constexpr double kPi = 3.14159265358979323846;
const std::string kExample = std::string(SILK_SOURCE_DIR) + "/tests/data/example.bvh";

// The message of the silk::Error `f` throws ("" if it throws nothing).
template <typename F>
std::string ErrorOf(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

Joint MakeJoint(const std::string& name, int parent, Vec3 offset, std::vector<Channel> channels) {
  Joint j;
  j.name = name;
  j.parent = parent;
  j.offset = offset;
  j.channels = std::move(channels);
  return j;
}

// Root with Xposition Yposition Zposition Zrotation Yrotation Xrotation and one ZYX child.
Motion TwoJointMotion(int frames) {
  Motion m;
  m.skeleton.joints.push_back(
      MakeJoint("Hips", -1, Vec3::Zero(),
                {{false, 0}, {false, 1}, {false, 2}, {true, 2}, {true, 1}, {true, 0}}));
  m.skeleton.joints.push_back(
      MakeJoint("Spine", 0, Vec3(0, 10, 0), {{true, 2}, {true, 1}, {true, 0}}));
  m.skeleton.joints.back().end_site = Vec3(0, 5, 0);
  m.frame_count = frames;
  m.values.assign(static_cast<size_t>(frames) * m.skeleton.channel_count(), 0.0);
  return m;
}

TEST(ParseGap, ReadsTwoFrameNumbers) {
  EXPECT_EQ(ParseGap("20:50"), (Gap{20, 50}));
  EXPECT_EQ(ParseGap("0:299"), (Gap{0, 299}));
  EXPECT_EQ(ParseGap("20:50").missing(), 29);
  EXPECT_EQ(GapName(Gap{7, 12}), "7:12");
}

TEST(ParseGap, MalformedTextIsAnErrorNamingIt) {
  for (const std::string text : {"", "20", "20-50", "x:5", "20:", ":50", "-3:5", "20:50:60",
                                 " 20:50", "20:5a", "2.5:9", "20:+50", "99999999999:5"}) {
    const std::string message = ErrorOf([&] { ParseGap(text); });
    EXPECT_NE(message.find("--gap '" + text + "': expected A:B"), std::string::npos)
        << "'" << text << "': " << message;
  }
}

TEST(ValidateGaps, AcceptsAndSortsValidGaps) {
  // A = 9 is the first gap with 10 context frames; B may be the last frame; a later gap's
  // context may start at an earlier gap's keyframe B (20 - 9 = 11, 59 - 9 = 50).
  const std::vector<Gap> gaps = ValidateGaps({{59, 80}, {9, 11}, {20, 50}, {100, 299}}, 300);
  EXPECT_EQ(gaps, (std::vector<Gap>{{9, 11}, {20, 50}, {59, 80}, {100, 299}}));
  EXPECT_EQ(ValidateGaps({{100, 190}}, 300), (std::vector<Gap>{{100, 190}}));  // 89 frames
}

TEST(ValidateGaps, EachErrorHasItsOwnMessage) {
  const std::vector<std::pair<std::vector<Gap>, std::string>> cases = {
      {{}, "no gap given"},
      {{{5, 40}}, "gap 5:40 needs 10 context frames before frame 5, the clip has only 6"},
      {{{8, 40}}, "gap 8:40 needs 10 context frames before frame 8, the clip has only 9"},
      {{{100, 300}}, "gap 100:300: no keyframe after the gap"},
      {{{100, 400}}, "the clip's last frame 299"},
      {{{100, 101}}, "gap 100:101 is empty"},
      {{{100, 100}}, "gap 100:100 is empty"},
      {{{100, 90}}, "gap 100:90 is empty"},
      {{{20, 50}, {40, 80}}, "gaps 20:50 and 40:80 overlap"},
      {{{40, 80}, {20, 50}}, "gaps 20:50 and 40:80 overlap"},
      {{{20, 50}, {20, 50}}, "gaps 20:50 and 20:50 overlap"},
      {{{20, 50}, {30, 40}}, "gaps 20:50 and 30:40 overlap"},
      {{{20, 50}, {49, 60}}, "gap 49:60 needs its context frames 40..49 outside gap 20:50"},
      {{{20, 50}, {58, 80}},
       "gap 58:80 needs its context frames 49..58 outside gap 20:50 "
       "(which generates frames 21..49): start it at frame 59 or later"},
  };
  for (const auto& [gaps, expected] : cases) {
    const std::string message = ErrorOf([&] { ValidateGaps(gaps, 300); });
    EXPECT_NE(message.find(expected), std::string::npos) << expected << " vs: " << message;
    EXPECT_EQ(message.find('\n'), std::string::npos) << message;
  }
}

TEST(InterpolateMotionGaps, SlerpWeightsAndLerpedPositions) {
  // Frames 0..10 at rest, frame 14: child rotated 90° about Y, root moved by (40, -8, 4).
  Motion m = TwoJointMotion(16);
  for (int f = 14; f < 16; ++f) {
    m.frame(f)[0] = 40.0;
    m.frame(f)[1] = -8.0;
    m.frame(f)[2] = 4.0;
    m.frame(f)[7] = 90.0;  // Spine Yrotation
  }
  const Motion original = m;
  InterpolateMotionGaps(&m, ValidateGaps({{10, 14}}, m.frame_count));
  const double expected_y[3] = {22.5, 45.0, 67.5};
  for (int k = 1; k <= 3; ++k) {
    const double* frame = m.frame(10 + k);
    EXPECT_NEAR(frame[0], 10.0 * k, 1e-9);
    EXPECT_NEAR(frame[1], -2.0 * k, 1e-9);
    EXPECT_NEAR(frame[2], 1.0 * k, 1e-9);
    for (int c : {3, 4, 5, 6, 8}) EXPECT_NEAR(frame[c], 0.0, 1e-9) << "channel " << c;
    EXPECT_NEAR(frame[7], expected_y[k - 1], 1e-9);
  }
  for (int f : {0, 5, 10, 14, 15}) {
    for (int c = 0; c < m.skeleton.channel_count(); ++c) {
      EXPECT_EQ(m.frame(f)[c], original.frame(f)[c]) << f << " " << c;
    }
  }
}

TEST(InterpolateMotionGaps, ShortestArcAndEulerContinuityFromTheFrameBeforeTheGap) {
  // The child turns about Z from 170° to 190°, written -170° at the keyframe: the short way is
  // +20° through 180°, and the curve continues from 170° (172, 174, ...) instead of wrapping.
  Motion m = TwoJointMotion(20);
  for (int f = 0; f <= 10; ++f) m.frame(f)[6] = 170.0;
  m.frame(19)[6] = -170.0;
  InterpolateMotionGaps(&m, ValidateGaps({{10, 19}}, m.frame_count));
  for (int f = 11; f < 19; ++f) {
    EXPECT_NEAR(m.frame(f)[6], 170.0 + 20.0 * (f - 10) / 9.0, 1e-9) << f;
    EXPECT_NEAR(m.frame(f)[7], 0.0, 1e-9);
    EXPECT_NEAR(m.frame(f)[8], 0.0, 1e-9);
  }
  EXPECT_EQ(m.frame(19)[6], -170.0);  // the keyframe is passed through
}

TEST(InterpolateMotionGaps, FramesOutsideTheGapsAreExactlyThoseOfTheInput) {
  const Motion original = ReadBvhFile(kExample);
  ASSERT_EQ(original.frame_count, 300);
  Motion m = original;
  const std::vector<Gap> gaps = ValidateGaps({{100, 130}, {150, 241}}, m.frame_count);
  InterpolateMotionGaps(&m, gaps);
  const int channels = m.skeleton.channel_count();
  for (int f = 0; f < m.frame_count; ++f) {
    const bool generated = (f > 100 && f < 130) || (f > 150 && f < 241);
    double largest_change = 0.0;
    for (int c = 0; c < channels; ++c) {
      if (!generated) {
        ASSERT_EQ(m.frame(f)[c], original.frame(f)[c]) << f << " " << c;
      }
      largest_change = std::max(largest_change, std::abs(m.frame(f)[c] - original.frame(f)[c]));
    }
    if (generated) {
      EXPECT_GT(largest_change, 1e-3) << "frame " << f << " was not generated";
    }
  }
  // The generated curves are continuous (the rotation from frame to frame is small).
  for (const Gap& gap : gaps) {
    for (int f = gap.a + 1; f < gap.b; ++f) {
      for (int c = 0; c < channels; ++c) {
        EXPECT_LT(std::abs(m.frame(f)[c] - m.frame(f - 1)[c]), 30.0) << f << " " << c;
      }
    }
  }
}

TEST(InterpolatePoses, TrajectoryTurnsTheShortWayAndRotationsSlerp) {
  const int joints = 2;
  const int size = PoseSize(joints);
  std::vector<double> a(size, 0.0), b(size, 0.0);
  a[0] = 0.0, a[1] = 10.0, b[0] = 30.0, b[1] = -20.0;
  a[2] = std::cos(170.0 * kPi / 180), a[3] = std::sin(170.0 * kPi / 180);
  b[2] = std::cos(-170.0 * kPi / 180), b[3] = std::sin(-170.0 * kPi / 180);
  for (int i = PosePositionOffset(); i < PoseRotationOffset(joints); ++i) a[i] = i, b[i] = 2 * i;
  const Vec6 identity = MatrixTo6D(Mat3::Identity());
  const Vec6 turned = MatrixTo6D(AxisRotation(0, kPi / 2));
  for (int k = 0; k < 6; ++k) {
    a[PoseRotationOffset(joints) + k] = identity[k];
    b[PoseRotationOffset(joints) + k] = turned[k];
    a[PoseRotationOffset(joints) + 6 + k] = turned[k];
    b[PoseRotationOffset(joints) + 6 + k] = turned[k];
  }
  const PoseMatrix out = InterpolatePoses(a.data(), b.data(), joints, 4);  // w = 0.2 .. 0.8
  ASSERT_EQ(out.rows(), 4);
  for (int k = 1; k <= 4; ++k) {
    const double w = k / 5.0;
    const auto pose = out.row(k - 1);
    EXPECT_NEAR(pose[0], 30.0 * w, 1e-12);
    EXPECT_NEAR(pose[1], 10.0 - 30.0 * w, 1e-12);
    const double yaw = 170.0 + 20.0 * w;  // through 180°, not back through 0°
    EXPECT_NEAR(pose[2], std::cos(yaw * kPi / 180), 1e-12);
    EXPECT_NEAR(pose[3], std::sin(yaw * kPi / 180), 1e-12);
    for (int i = PosePositionOffset(); i < PoseRotationOffset(joints); ++i) {
      EXPECT_NEAR(pose[i], (1 + w) * i, 1e-12);
    }
    const Mat3 r0 = SixDToMatrix(pose.data() + PoseRotationOffset(joints));
    EXPECT_TRUE(r0.isApprox(AxisRotation(0, w * kPi / 2), 1e-12)) << k;
    const Mat3 r1 = SixDToMatrix(pose.data() + PoseRotationOffset(joints) + 6);
    EXPECT_TRUE(r1.isApprox(AxisRotation(0, kPi / 2), 1e-12)) << k;
  }
}

TEST(GapWindows, ShapeContextVelocitiesAndNeighbours) {
  const Motion motion = ReadBvhFile(kExample);
  const FeatureRig rig = DetectFeatureRig(motion);
  const PoseMatrix poses = PosesOf(motion, rig);
  const int joints = motion.skeleton.joint_count();
  // 9:20 starts at the clip's first frame; 29:60 has frame 19 (a generated frame) before its
  // context; 100:299 ends at the clip's last frame; 70:90 is an ordinary gap.
  const std::vector<Gap> gaps = ValidateGaps({{9, 20}, {29, 60}, {70, 90}, {100, 299}}, 300);
  const std::vector<GapWindow> windows = GapWindowsOf(poses, motion.fps(), gaps);
  ASSERT_EQ(windows.size(), 4u);
  std::vector<double> velocity(PoseSize(joints));
  for (const GapWindow& w : windows) {
    const Gap& g = w.gap;
    ASSERT_EQ(w.poses.rows(), g.b - g.a + 10);
    ASSERT_EQ(w.velocities.rows(), w.poses.rows());
    EXPECT_EQ(w.joints, joints);
    EXPECT_DOUBLE_EQ(w.fps, motion.fps());
    for (int r = 0; r < 10; ++r) EXPECT_EQ(w.poses.row(r), poses.row(g.a - 9 + r)) << r;
    EXPECT_EQ(w.poses.row(w.target_row()), poses.row(g.b));
    for (int r = 10; r < w.target_row(); ++r) {
      EXPECT_TRUE(w.poses.row(r).isZero(0.0));
      EXPECT_TRUE(w.velocities.row(r).isZero(0.0));
    }
    for (int r = 1; r < 10; ++r) {
      VelocityOf(poses.row(g.a - 10 + r).data(), poses.row(g.a - 9 + r).data(), joints,
                 motion.fps(), velocity.data());
      for (int i = 0; i < PoseSize(joints); ++i) {
        ASSERT_NEAR(w.velocities(r, i), velocity[i], 1e-12) << r << " " << i;
      }
    }
  }
  // First context row: (t-1, t) for 70:90; (t, t+1) at the clip start and after a gap.
  EXPECT_EQ(windows[2].before_context, poses.row(60));
  EXPECT_EQ(windows[0].before_context.size(), 0);
  EXPECT_EQ(windows[1].before_context.size(), 0);
  VelocityOf(poses.row(20).data(), poses.row(21).data(), joints, motion.fps(), velocity.data());
  for (int i = 0; i < PoseSize(joints); ++i)
    EXPECT_NEAR(windows[1].velocities(0, i), velocity[i], 1e-12);
  VelocityOf(poses.row(0).data(), poses.row(1).data(), joints, motion.fps(), velocity.data());
  for (int i = 0; i < PoseSize(joints); ++i)
    EXPECT_NEAR(windows[0].velocities(0, i), velocity[i], 1e-12);
  // Target row: (b, b+1), zero when the clip ends at b.
  EXPECT_EQ(windows[2].after_target, poses.row(91));
  VelocityOf(poses.row(90).data(), poses.row(91).data(), joints, motion.fps(), velocity.data());
  for (int i = 0; i < PoseSize(joints); ++i) {
    EXPECT_NEAR(windows[2].velocities(windows[2].target_row(), i), velocity[i], 1e-12);
  }
  EXPECT_EQ(windows[3].after_target.size(), 0);
  EXPECT_TRUE(windows[3].velocities.row(windows[3].target_row()).isZero(0.0));
  // The BVH overload builds the same windows from the frames it needs.
  const std::vector<GapWindow> from_motion = GapWindowsOf(motion, rig, gaps);
  for (size_t i = 0; i < windows.size(); ++i) {
    EXPECT_TRUE(from_motion[i].poses.isApprox(windows[i].poses, 1e-12));
    EXPECT_TRUE(from_motion[i].velocities.isApprox(windows[i].velocities, 1e-12));
  }
}

TEST(GapWindows, CanonicalPosesAndBackToWorld) {
  const Motion motion = ReadBvhFile(kExample);
  const PoseMatrix poses = PosesOf(motion, DetectFeatureRig(motion));
  const GapWindow w = GapWindowsOf(poses, motion.fps(), {{150, 170}})[0];
  const PoseMatrix canonical = CanonicalWindowPoses(w);
  const auto anchor = canonical.row(w.anchor_row());
  EXPECT_NEAR(anchor[0], 0.0, 1e-9);
  EXPECT_NEAR(anchor[1], 0.0, 1e-9);
  EXPECT_NEAR(anchor[2], 1.0, 1e-12);
  EXPECT_NEAR(anchor[3], 0.0, 1e-12);
  for (int r = 10; r < w.target_row(); ++r) EXPECT_TRUE(canonical.row(r).isZero(0.0));
  // Joint features are root-relative: canonicalisation leaves them alone.
  EXPECT_EQ(canonical.rightCols(canonical.cols() - 4), w.poses.rightCols(w.poses.cols() - 4));
  // The keyframe moved: a real test of the inverse.
  EXPECT_GT(std::abs(canonical(w.target_row(), 0) - w.poses(w.target_row(), 0)), 1.0);
  PoseMatrix back = canonical;
  WorldOfCanonical(w, &back);
  for (int r : {0, 5, 9, w.target_row()}) {
    for (int i = 0; i < 4; ++i) EXPECT_NEAR(back(r, i), w.poses(r, i), 1e-9) << r << " " << i;
  }
}

TEST(FillPoses, OneCallForAllGapsAndOnlyGapRowsChange) {
  const Motion motion = ReadBvhFile(kExample);
  const PoseMatrix original = PosesOf(motion, DetectFeatureRig(motion));
  PoseMatrix poses = original;
  const std::vector<Gap> gaps = ValidateGaps({{20, 50}, {150, 241}}, 300);
  int calls = 0;
  const PoseFiller interpolation = InterpolationFiller();
  FillPoses(&poses, 30.0, gaps,
            [&](const std::vector<GapWindow>& windows, std::vector<PoseMatrix>* generated) {
              ++calls;
              ASSERT_EQ(windows.size(), 2u);
              ASSERT_EQ(generated->size(), 2u);
              interpolation(windows, generated);
            });
  EXPECT_EQ(calls, 1);
  for (int f = 0; f < 300; ++f) {
    const bool generated = (f > 20 && f < 50) || (f > 150 && f < 241);
    if (!generated) {
      EXPECT_EQ(poses.row(f), original.row(f)) << f;
    } else {
      EXPECT_FALSE(poses.row(f).isApprox(original.row(f), 1e-6)) << f;
    }
  }
  const PoseMatrix expected =
      InterpolatePoses(original.row(150).data(), original.row(241).data(), 22, 90);
  EXPECT_EQ(poses.middleRows(151, 90), expected);
}

TEST(FillPoses, AFillerOfTheWrongShapeIsAnError) {
  PoseMatrix poses = PoseMatrix::Zero(40, PoseSize(3));
  poses.col(2).setOnes();
  const std::string message = ErrorOf([&] {
    FillPoses(&poses, 30.0, {{10, 20}},
              [](const std::vector<GapWindow>&, std::vector<PoseMatrix>* generated) {
                (*generated)[0] = PoseMatrix::Zero(3, PoseSize(3));
              });
  });
  EXPECT_NE(message.find("returned 3x31 poses for gap 10:20, expected 9x31"), std::string::npos)
      << message;
}

TEST(FillMotion, TruePosesThroughTheSeamReproduceTheClip) {
  // A filler that returns the clip's own poses: after IK and Euler conversion the gap frames
  // must put every joint where the input has it.
  const Motion original = ReadBvhFile(kExample);
  const FeatureRig rig = DetectFeatureRig(original);
  const PoseMatrix poses = PosesOf(original, rig);
  Motion m = original;
  const std::vector<Gap> gaps = ValidateGaps({{100, 130}, {200, 290}}, 300);
  FillMotion(
      &m, rig, gaps,
      [&](const std::vector<GapWindow>& windows, std::vector<PoseMatrix>* generated) {
        for (size_t i = 0; i < windows.size(); ++i) {
          (*generated)[i] = poses.middleRows(windows[i].gap.a + 1, windows[i].gap.missing());
        }
      },
      FindIkChains(m.skeleton, IkMode::kLegs));
  for (int f = 0; f < 300; ++f) {
    const bool generated = (f > 100 && f < 130) || (f > 200 && f < 290);
    if (!generated) {
      for (int c = 0; c < m.skeleton.channel_count(); ++c) {
        ASSERT_EQ(m.frame(f)[c], original.frame(f)[c]);
      }
      continue;
    }
    const GlobalPose got = GlobalPoseOf(m, f);
    const GlobalPose want = GlobalPoseOf(original, f);
    for (int j = 0; j < m.skeleton.joint_count(); ++j) {
      ASSERT_LT((got.position[j] - want.position[j]).norm(), 1e-6) << f << " " << j;
    }
    for (int c = 0; c < m.skeleton.channel_count(); ++c) {
      ASSERT_LT(std::abs(m.frame(f)[c] - m.frame(f - 1)[c]), 30.0) << f << " " << c;
    }
  }
}

}  // namespace
}  // namespace silk
