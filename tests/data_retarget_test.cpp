// Retargeting on real motion (docs/retargeting.md): round trips LaFAN1 -> Bandai Namco's rig ->
// LaFAN1 over the 27 LaFAN1 takes and Bandai -> LaFAN1 -> Bandai over dataset-1 keep bone
// directions and the root path; a rig built from a LaFAN1 take with Mixamo names, another rest
// pose and other bone lengths retargets back onto LaFAN1's exactly and fills like the take
// itself through the joint map; every clip of the other-rigs folder fills through the map with
// its given frames bit for bit.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "dataio/bvh.h"
#include "dataio/fk.h"
#include "dataio/ik.h"
#include "dataio/joint_map.h"
#include "dataio/mirror.h"
#include "dataio/reconstruct.h"
#include "dataio/retarget.h"
#include "lib/fill/inbetweener.h"
#include "lib/fill/through_map.h"
#include "lib/fill/fill_clip.h"
#include "lib/windows/gaps.h"

namespace silk {
namespace {

namespace fs = std::filesystem;

const std::string kData = SILK_SHARED_DATA;
const std::string kShipped = std::string(SILK_SOURCE_DIR) + "/models/silk-small-lafan1.safetensors";
const std::string kBandaiReference = kData + "/bandai-namco-1/dataset-1_walk_normal_001.bvh";
const std::string kLafanReference = kData + "/lafan1/walk4_subject1.bvh";

std::vector<std::string> BvhFiles(const std::string& folder) {
  std::vector<std::string> files;
  for (const auto& entry : fs::directory_iterator(folder))
    if (entry.path().extension() == ".bvh") files.push_back(entry.path().string());
  std::sort(files.begin(), files.end());
  return files;
}

RigProfile ProfileOf(const Motion& motion) { return ProfileOfMotion(motion, FindJointMap(motion)); }

double AngleDegrees(const Vec3& a, const Vec3& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) * kRadToDeg;
}

// Bone directions (each mapped slot to its next mapped joint down the limb or chain) and the
// root path (the hip centre on the ground) of a clip, against the same clip retargeted onto
// another rig and back, every `step`-th frame.
struct RoundTrip {
  double angle_sum = 0, angle_max = 0, root_max = 0;
  double spine_max = 0, limb_max = 0;  // the spine chain's bones; every other bone
  long bones = 0, over_5 = 0;              // bones, and those turned by more than 5 degrees
  void Add(const Motion& motion, const RigProfile& own, const RigProfile& other, int step) {
    const Retargeter there(own, other), back(other, own);
    const JointMap& map = own.map;
    std::vector<std::pair<int, int>> bones_of = {
        {kThighL, kShinL},       {kShinL, kFootL},         {kFootL, kToeL},
        {kThighR, kShinR},       {kShinR, kFootR},         {kFootR, kToeR},
        {kUpperArmL, kForearmL}, {kForearmL, kHandL},      {kUpperArmR, kForearmR},
        {kForearmR, kHandR},     {kClavicleL, kUpperArmL}, {kClavicleR, kUpperArmR},
        {kNeck1, kHead}};
    // The spine chain, which is resampled between rigs with other numbers of spine joints.
    const int spines = map.spine_count();
    for (int i = 0; i < spines; ++i)
      bones_of.push_back({kSpine1 + i, i + 1 < spines ? kSpine1 + i + 1
                                       : map.joint[kNeck1] >= 0 ? kNeck1 : kHead});
    for (int f = 0; f < motion.frame_count; f += step) {
      const GlobalPose truth = GlobalPoseOf(motion, f);
      const GlobalPose trip = back.Retarget(there.Retarget(truth));
      for (const auto& [from, to] : bones_of) {
        const int a = map.joint[from], b = map.joint[to];
        if (a < 0 || b < 0) continue;
        const double angle = AngleDegrees(truth.position[b] - truth.position[a],
                                          trip.position[b] - trip.position[a]);
        angle_sum += angle;
        angle_max = std::max(angle_max, angle);
        over_5 += angle > 5 ? 1 : 0;
        if (from >= kSpine1 && from < kSpine1 + kMaxSpineSlots)
          spine_max = std::max(spine_max, angle);
        else
          limb_max = std::max(limb_max, angle);
        ++bones;
      }
      const Vec3 hips = 0.5 * (truth.position[map.joint[kThighL]] + truth.position[map.joint[kThighR]]);
      const Vec3 hips_trip =
          0.5 * (trip.position[map.joint[kThighL]] + trip.position[map.joint[kThighR]]);
      root_max = std::max(root_max, Eigen::Vector2d(hips.x() - hips_trip.x(),
                                                    hips.z() - hips_trip.z()).norm());
    }
  }
  double mean() const { return angle_sum / bones; }
};

// Every clip of `folder` retargeted onto `reference`'s rig and back, every `step`-th frame,
// printed as "LABEL, N clips: ...".
RoundTrip RoundTripOf(const std::string& folder, const std::string& reference, int step,
                      const char* label, int* clips) {
  const RigProfile other = ProfileOf(ReadBvhFile(reference));
  RoundTrip trip;
  *clips = 0;
  for (const std::string& path : BvhFiles(folder)) {
    const Motion motion = ReadBvhFile(path);
    trip.Add(motion, ProfileOf(motion), other, step);
    ++*clips;
  }
  std::printf("%s, %d %s: bone directions mean %.4f, worst %.4f deg (limbs and neck %.4f, spine "
              "%.4f); %ld of %ld bones over 5 deg; root path worst %.5f cm\n",
              label, *clips, *clips == 27 ? "takes" : "clips", trip.mean(), trip.angle_max,
              trip.limb_max, trip.spine_max, trip.over_5, trip.bones, trip.root_max);
  return trip;
}

TEST(RetargetReal, LafanToBandaiAndBackKeepsBoneDirectionsAndTheRootPath) {
  int takes = 0;
  const RoundTrip trip =
      RoundTripOf(kData + "/lafan1", kBandaiReference, 25, "LaFAN1 -> Bandai -> LaFAN1", &takes);
  EXPECT_EQ(takes, 27);
  EXPECT_LT(trip.mean(), 1.0);
  EXPECT_LT(trip.limb_max, 5.0);
  // Three spine joints through Bandai's two and back: a sharp bend of the middle one is not
  // kept whole (the chain is resampled along a smooth curve through its joints).
  EXPECT_LT(trip.spine_max, 7.0);
  EXPECT_LT(trip.root_max, 1.0);
}

TEST(RetargetReal, BandaiToLafanAndBackKeepsBoneDirectionsAndTheRootPath) {
  int clips = 0;
  const RoundTrip trip = RoundTripOf(kData + "/bandai-namco-1", kLafanReference, 10,
                                     "Bandai -> LaFAN1 -> Bandai", &clips);
  EXPECT_EQ(clips, 174);
  EXPECT_LT(trip.mean(), 1.0);
  EXPECT_LT(trip.limb_max, 5.0);
  EXPECT_LT(trip.spine_max, 2.0);
  EXPECT_LT(trip.root_max, 1.0);
}

// A LaFAN1 take on a rig of its own: Mixamo names, every joint's frame turned by a fixed
// rotation (another rest pose and other bone axes), bones `scale` times as long. Its world
// positions are the take's times `scale`.
Motion MixamoRigOf(const Motion& take, double scale) {
  const Skeleton& skeleton = take.skeleton;
  const int joints = skeleton.joint_count();
  std::mt19937 random(7);
  std::uniform_real_distribution<double> angle(-1.2, 1.2);
  std::vector<Mat3> turn(joints);
  for (int j = 0; j < joints; ++j)
    turn[j] = AxisRotation(0, angle(random)) * AxisRotation(1, angle(random)) *
              AxisRotation(2, angle(random));
  Motion rig = take;
  for (int j = 0; j < joints; ++j) {
    Joint& joint = rig.skeleton.joints[j];
    joint.name = "mixamorig:" + joint.name;
    const int p = joint.parent;
    const Mat3 parent_turn = p < 0 ? Mat3::Identity() : turn[p];
    joint.offset = parent_turn.transpose() * joint.offset * scale;
    if (joint.end_site) joint.end_site = turn[j].transpose() * *joint.end_site * scale;
  }
  for (int f = 0; f < take.frame_count; ++f) {
    const GlobalPose pose = GlobalPoseOf(take, f);
    GlobalPose turned = pose;
    for (int j = 0; j < joints; ++j) {
      turned.rotation[j] = pose.rotation[j] * turn[j];
      turned.position[j] = pose.position[j] * scale;
    }
    ChannelsOfGlobalPose(rig.skeleton, turned, f > 0 ? rig.frame(f - 1) : nullptr, rig.frame(f));
  }
  return rig;
}

TEST(RetargetReal, AMixamoRigOfALafanTakeRetargetsBackExactly) {
  Motion take = ReadBvhFile(kLafanReference);
  take.frame_count = 600;
  take.values.resize(600 * take.skeleton.channel_count());
  const Motion rig = MixamoRigOf(take, 1.3);
  const JointMap map = FindJointMap(rig);
  EXPECT_EQ(map.joint, FindJointMap(take).joint) << map.found_by;
  const Retargeter back(ProfileOfMotion(rig, map), ProfileOf(take));
  EXPECT_NEAR(back.scale(), 1 / 1.3, 1e-9);
  double worst = 0;
  for (int f = 0; f < take.frame_count; f += 7) {
    const GlobalPose truth = GlobalPoseOf(take, f);
    const GlobalPose out = back.Retarget(GlobalPoseOf(rig, f));
    for (int j = 0; j < take.skeleton.joint_count(); ++j)
      worst = std::max(worst, (truth.position[j] - out.position[j]).norm());
  }
  std::printf("Mixamo rig of walk4_subject1 (scale 1.3, frames turned) -> LaFAN1: worst joint "
              "position error %.3g cm\n", worst);
  EXPECT_LT(worst, 1e-6);
}

// Mean distance of every joint from the truth over the frames of `gaps`, scaled by `scale`.
double GapError(const Motion& truth, const Motion& filled, const std::vector<Gap>& gaps,
                double scale = 1) {
  double sum = 0;
  long count = 0;
  for (const Gap& gap : gaps)
    for (int f = gap.a + 1; f < gap.b; ++f) {
      const GlobalPose t = GlobalPoseOf(truth, f), p = GlobalPoseOf(filled, f);
      for (size_t j = 0; j < t.position.size(); ++j, ++count)
        sum += (t.position[j] - p.position[j]).norm() * scale;
    }
  return sum / count;
}

bool SameFrame(const Motion& a, const Motion& b, int f) {
  const int channels = a.skeleton.channel_count();
  return std::equal(a.frame(f), a.frame(f) + channels, b.frame(f));
}

TEST(FillThroughMapReal, AMixamoRigOfALafanTakeFillsLikeTheTake) {
  Motion take = ReadBvhFile(kData + "/lafan1/obstacles1_subject5.bvh");
  take.frame_count = 1000;
  take.values.resize(1000 * take.skeleton.channel_count());
  const Motion rig = MixamoRigOf(take, 0.8);
  Inbetweener model(kShipped);
  model.set_mirror_average(MirrorMapFor(MirrorMode::kAuto, model.skeleton(), model.rig(), ""));
  const std::vector<Gap> gaps = {{100, 131}, {300, 316}, {500, 546}, {800, 831}};
  const std::vector<IkChain> chains = FindIkChains(model.skeleton(), IkMode::kLegs);
  Motion direct = take;
  FillMotion(&direct, model.rig(), gaps, model.Filler(), chains);
  Motion mapped = rig;
  const RigBridge bridge(ProfileOfMotion(rig, FindJointMap(rig)), ModelRigProfile(model),
                         ModelFramesPerSecond(model));
  FillMotionThroughMap(&mapped, bridge, model.rig(), gaps, model.Filler(), chains);
  Motion interp = take;
  InterpolateMotionGaps(&interp, gaps);
  const double direct_error = GapError(take, direct, gaps);
  const double mapped_error = GapError(rig, mapped, gaps, 1 / 0.8);
  const double interp_error = GapError(take, interp, gaps);
  // The same fill: the two differ by how far the rig's frames found from the take itself are
  // from those found from the model's mean pose.
  double difference = 0;
  long count = 0;
  for (const Gap& gap : gaps)
    for (int f = gap.a + 1; f < gap.b; ++f) {
      const GlobalPose d = GlobalPoseOf(direct, f), m = GlobalPoseOf(mapped, f);
      for (size_t j = 0; j < d.position.size(); ++j, ++count)
        difference += (d.position[j] - m.position[j] / 0.8).norm();
    }
  difference /= count;
  std::printf("obstacles1_subject5, 4 gaps: direct %.3f cm, through the map %.3f cm, "
              "interpolation %.3f cm; direct vs mapped %.3f cm\n",
              direct_error, mapped_error, interp_error, difference);
  EXPECT_LT(difference, 4.0);
  EXPECT_LT(mapped_error, 1.15 * direct_error);
  EXPECT_LT(mapped_error, interp_error);
  for (int f = 0; f < rig.frame_count; ++f) {
    bool inside = false;
    for (const Gap& gap : gaps) inside = inside || (f > gap.a && f < gap.b);
    if (!inside) {
      ASSERT_TRUE(SameFrame(rig, mapped, f)) << "frame " << f;
    }
  }
}

// End Sites say nothing of a rig's anatomy (LaFAN1's have zero length; Blender's importer gives
// them a tail of its own): changing them changes neither the profile nor the fill.
TEST(FillThroughMapReal, EndSitesDoNotChangeTheFill) {
  Motion take = ReadBvhFile(kData + "/lafan1/obstacles1_subject5.bvh");
  take.frame_count = 300;
  take.values.resize(300 * take.skeleton.channel_count());
  const Motion rig = MixamoRigOf(take, 1.0);
  Motion tailed = rig;
  for (Joint& joint : tailed.skeleton.joints)
    if (joint.end_site) joint.end_site = Vec3(3.0, -4.0, 12.0);
  Inbetweener model(kShipped);
  const RigProfile model_profile = ModelRigProfile(model);
  const std::vector<IkChain> chains = FindIkChains(model.skeleton(), IkMode::kLegs);
  const std::vector<Gap> gaps = {{100, 131}};
  Motion a = rig, b = tailed;
  FillMotionThroughMap(&a, RigBridge(ProfileOfMotion(rig, FindJointMap(rig)), model_profile, 30),
                       model.rig(), gaps, model.Filler(), chains);
  FillMotionThroughMap(&b,
                       RigBridge(ProfileOfMotion(tailed, FindJointMap(tailed)), model_profile, 30),
                       model.rig(), gaps, model.Filler(), chains);
  double worst = 0;
  for (int f = 101; f < 131; ++f)
    for (int c = 0; c < rig.skeleton.channel_count(); ++c)
      worst = std::max(worst, std::abs(a.frame(f)[c] - b.frame(f)[c]));
  EXPECT_LT(worst, 1e-9);
}

TEST(FillThroughMapReal, EveryOtherRigClipFillsWithItsGivenFramesKept) {
  Inbetweener model(kShipped);
  model.set_mirror_average(MirrorMapFor(MirrorMode::kAuto, model.skeleton(), model.rig(), ""));
  const RigProfile model_profile = ModelRigProfile(model);
  const std::vector<IkChain> chains = FindIkChains(model.skeleton(), IkMode::kLegs);
  int clips = 0;
  for (const std::string& path : BvhFiles(kData + "/other-rigs")) {
    const Motion motion = ReadBvhFile(path);
    const JointMap map = FindJointMap(motion);
    const RigBridge bridge(ProfileOfMotion(motion, map), model_profile, 30);
    // A one-second gap after 10 model frames of context (a third of a second).
    const int a = static_cast<int>(std::ceil(0.4 * motion.fps()));
    const int b = a + static_cast<int>(std::lround(motion.fps()));
    ASSERT_LT(b, motion.frame_count) << path;
    const std::vector<Gap> gaps = {{a, b}};
    Motion filled = motion;
    FillMotionThroughMap(&filled, bridge, model.rig(), gaps, model.Filler(), chains);
    Motion interp = motion;
    InterpolateMotionGaps(&interp, gaps);
    for (int f = 0; f < motion.frame_count; ++f)
      if (f <= a || f >= b) {
        ASSERT_TRUE(SameFrame(motion, filled, f)) << path << " frame " << f;
      }
    // The fill meets the given frames without a jump: its first and last steps are within
    // three times the largest step of the clip's own motion (a standing idle's fill moves more
    // than the idle itself).
    auto step = [&](const Motion& m, int f) {
      const GlobalPose p = GlobalPoseOf(m, f), q = GlobalPoseOf(m, f + 1);
      double worst = 0;
      for (size_t j = 0; j < p.position.size(); ++j)
        worst = std::max(worst, (p.position[j] - q.position[j]).norm());
      return worst;
    };
    double own = 0;
    for (int f = 0; f + 1 < motion.frame_count; ++f) own = std::max(own, step(motion, f));
    // The metarig's clip is a standing idle that interpolation fills to within 1 cm; the model
    // (trained on LaFAN1) moves its hips about 4 cm in its first frame there, five times the
    // clip's own largest step (docs/retargeting.md, "Limits").
    const double bound = path.find("metarig") != std::string::npos ? 5 * own : 3 * own;
    EXPECT_LE(step(filled, a), bound) << path;
    EXPECT_LE(step(filled, b - 1), bound) << path;
    std::printf("%s: %s; gap %d:%d, fill %.4f, interpolation %.4f (clip units)\n",
                fs::path(path).filename().c_str(), map.found_by.c_str(), a, b,
                GapError(motion, filled, gaps), GapError(motion, interp, gaps));
    ++clips;
  }
  EXPECT_EQ(clips, 5);
}

}  // namespace
}  // namespace silk
