// BVH -> features -> feature stream (float32) -> IK reconstruction -> BVH text -> BVH on every
// file of the real data: every joint's global position within 1e-3 cm of the original, every
// frame (design section 5). Also the facing axis LaFAN1 must get (lafan1-benchmark.md 1.5).

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "dataio/bvh.h"
#include "dataio/feature_stream.h"
#include "dataio/features.h"
#include "dataio/fk.h"
#include "dataio/ik.h"
#include "dataio/reconstruct.h"

namespace silk {
namespace {

namespace fs = std::filesystem;

std::vector<std::string> BvhFiles(const std::string& folder) {
  std::vector<std::string> files;
  const fs::path dir = fs::path(SILK_SHARED_DATA) / folder;
  if (!fs::is_directory(dir)) return files;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().extension() == ".bvh") files.push_back(entry.path().string());
  }
  std::sort(files.begin(), files.end());
  return files;
}

struct Worst {
  double error = 0;
  std::string file;
  int frame = -1;
  std::string joint;
};

// Round trip of one motion; returns its worst joint position error (cm) and where. IK values
// rounded to `precision` (ReconstructOptions::value_precision; 0: exact IK).
Worst RoundTrip(const Motion& original, const std::string& name, IkMode ik, FeatureRig* rig_out,
                double precision = kFloat32Precision) {
  const FeatureRig rig = DetectFeatureRig(original);
  *rig_out = rig;
  FeatureClip clip;
  clip.header.skeleton = original.skeleton;
  clip.header.frame_time = original.frame_time;
  clip.header.rig = rig;
  clip.poses = PosesOf(original, rig);
  const FeatureClip stored = ParseFeatureStream(FormatFeatureStream(clip), name + ".feat");
  ReconstructOptions options;
  options.ik_chains = FindIkChains(stored.header.skeleton, ik);
  options.value_precision = precision;
  const Motion rebuilt =
      MotionOfPoses(stored.poses, stored.header.skeleton, stored.header.frame_time, options);
  const Motion back = ParseBvh(FormatBvh(rebuilt), name + " (rewritten)");
  EXPECT_TRUE(back.skeleton == original.skeleton) << name;
  EXPECT_EQ(back.frame_count, original.frame_count) << name;
  EXPECT_NEAR(back.frame_time, original.frame_time, 1e-9) << name;
  Worst worst;
  worst.file = name;
  for (int f = 0; f < original.frame_count && f < back.frame_count; ++f) {
    const GlobalPose a = GlobalPoseOf(original, f);
    const GlobalPose b = GlobalPoseOf(back, f);
    for (size_t j = 0; j < a.position.size(); ++j) {
      const double e = (a.position[j] - b.position[j]).norm();
      if (e > worst.error) {
        worst.error = e;
        worst.frame = f;
        worst.joint = original.skeleton.joints[j].name;
      }
    }
  }
  return worst;
}

Worst RoundTrip(const std::string& path, IkMode ik, FeatureRig* rig_out) {
  return RoundTrip(ReadBvhFile(path), path, ik, rig_out);
}

void CheckDataset(const std::string& folder, int min_files, int expected_forward_axis) {
  const std::vector<std::string> files = BvhFiles(folder);
  if (files.empty()) GTEST_SKIP() << "no data in " << SILK_SHARED_DATA << "/" << folder;
  EXPECT_GE(static_cast<int>(files.size()), min_files);
  Worst worst;
  for (const std::string& path : files) {
    FeatureRig rig;
    Worst w = RoundTrip(path, IkMode::kLegs, &rig);
    EXPECT_LT(w.error, 1e-3) << path << " frame " << w.frame << " joint " << w.joint;
    EXPECT_EQ(rig.forward.axis, expected_forward_axis) << path;
    EXPECT_EQ(rig.forward.sign, 1) << path;
    if (w.error > worst.error) worst = w;
  }
  std::printf(
      "[ roundtrip] %-16s %3zu files, worst joint position error %.3g cm (%s, frame %d, %s)\n",
      folder.c_str(), files.size(), worst.error, fs::path(worst.file).filename().c_str(),
      worst.frame, worst.joint.c_str());
}

TEST(RoundTrip, Lafan1) { CheckDataset("lafan1", 27, /*+Y*/ 1); }
TEST(RoundTrip, Lafan1Excerpts) { CheckDataset("lafan1-excerpts", 82, /*+Y*/ 1); }
TEST(RoundTrip, BandaiNamco) { CheckDataset("bandai-namco-1", 174, /*+Z*/ 2); }

TEST(RoundTrip, WithoutIkAndWithLimbsToo) {
  for (const std::string folder : {"lafan1-excerpts", "bandai-namco-1"}) {
    const std::vector<std::string> files = BvhFiles(folder);
    if (files.empty()) GTEST_SKIP() << "no data";
    FeatureRig rig;
    for (IkMode mode : {IkMode::kNone, IkMode::kLimbs}) {
      Worst w = RoundTrip(files.front(), mode, &rig);
      EXPECT_LT(w.error, 1e-3) << files.front();
    }
  }
}

TEST(RoundTrip, IkFindsBothLegsAndArmsOnTheRealSkeletons) {
  for (const std::string folder : {"lafan1", "bandai-namco-1"}) {
    const std::vector<std::string> files = BvhFiles(folder);
    if (files.empty()) GTEST_SKIP() << "no data";
    const Motion m = ReadBvhFile(files.front());
    EXPECT_EQ(FindIkChains(m.skeleton, IkMode::kLegs).size(), 2u) << folder;
    EXPECT_EQ(FindIkChains(m.skeleton, IkMode::kLimbs).size(), 4u) << folder;
  }
}

// Straight limbs: the analytic two-bone solve is singular at full extension, where
// float32 noise in the stream would move knees by up to 0.01 cm without the IK's tolerance.

// The frames `frames` of `m` with the mid joint of every arm and leg chain straightened (its
// rotation channels 0: thigh and shin, upper arm and forearm lie along one local axis in both
// datasets) or bent by `degrees` about its local Z (0.1: 179.9° between the bones).
Motion WithStraightLimbs(const Motion& m, const std::vector<int>& frames, double degrees) {
  Motion out = m;
  out.values.clear();
  out.frame_count = 0;
  const int channels = m.skeleton.channel_count();
  const std::vector<int> offsets = m.skeleton.channel_offsets();
  for (int f : frames) {
    std::vector<double> line(m.frame(f), m.frame(f) + channels);
    for (const IkChain& chain : FindIkChains(m.skeleton, IkMode::kLimbs)) {
      const Joint& mid = m.skeleton.joints[chain.mid];
      for (size_t c = 0; c < mid.channels.size(); ++c) {
        if (!mid.channels[c].is_rotation) continue;
        line[offsets[chain.mid] + c] = mid.channels[c].axis == 2 ? degrees : 0.0;
      }
    }
    out.values.insert(out.values.end(), line.begin(), line.end());
    ++out.frame_count;
  }
  return out;
}

struct StraightCase {
  std::string name;
  Motion motion;
};

void CheckStraightCases(const std::string& label, const std::vector<StraightCase>& cases,
                        int expected_forward_axis) {
  for (IkMode ik : {IkMode::kLegs, IkMode::kLimbs}) {
    Worst worst, exact_worst;
    for (const StraightCase& c : cases) {
      FeatureRig rig;
      const Worst w = RoundTrip(c.motion, c.name, ik, &rig);
      EXPECT_LT(w.error, 1e-3) << c.name << " frame " << w.frame << " joint " << w.joint;
      EXPECT_EQ(rig.forward.axis, expected_forward_axis) << c.name;
      if (w.error > worst.error) worst = w;
      const Worst exact = RoundTrip(c.motion, c.name, ik, &rig, /*precision=*/0.0);
      if (exact.error > exact_worst.error) exact_worst = exact;
    }
    std::printf(
        "[ straight ] %-22s --ik %-5s worst joint position error %.3g cm (%s, frame %d, %s); "
        "exact IK %.3g cm\n",
        label.c_str(), ik == IkMode::kLegs ? "legs" : "limbs", worst.error,
        fs::path(worst.file).filename().c_str(), worst.frame, worst.joint.c_str(),
        exact_worst.error);
  }
}

// Our own 31-joint CMU-named clips (tests/data/README.md): a T-pose, a walk with straight and
// 179.9° knees, 120 fps.
TEST(RoundTrip, StraightLimbFixtures) {
  std::vector<StraightCase> cases;
  for (const std::string name : {"cmu-like-tpose.bvh", "straight-leg-walk.bvh"}) {
    const std::string path = std::string(SILK_SOURCE_DIR) + "/tests/data/" + name;
    cases.push_back({path, ReadBvhFile(path)});
    EXPECT_EQ(FindIkChains(cases.back().motion.skeleton, IkMode::kLimbs).size(), 4u) << name;
  }
  CheckStraightCases("tests/data", cases, /*+Z*/ 2);
}

// Frames of the real data (the first frame, a T-pose in LaFAN1, the last, and 20 in between
// of the first two files of each folder) with straightened and 179.9° knees and elbows.
TEST(RoundTrip, StraightenedLimbsOfTheRealData) {
  for (const auto& [folder, forward] : std::vector<std::pair<std::string, int>>{
           {"lafan1", 1}, {"lafan1-excerpts", 1}, {"bandai-namco-1", 2}}) {
    std::vector<std::string> files = BvhFiles(folder);
    if (files.empty()) GTEST_SKIP() << "no data in " << SILK_SHARED_DATA << "/" << folder;
    files.resize(std::min<size_t>(files.size(), 2));
    std::vector<StraightCase> cases;
    for (const std::string& path : files) {
      const Motion m = ReadBvhFile(path);
      std::vector<int> frames;
      for (int k = 0; k <= 21; ++k) frames.push_back(k * (m.frame_count - 1) / 21);
      for (double degrees : {0.0, 0.1}) {
        cases.push_back({path + (degrees == 0 ? " straight" : " 179.9"),
                         WithStraightLimbs(m, frames, degrees)});
      }
    }
    CheckStraightCases(folder, cases, forward);
  }
}

}  // namespace
}  // namespace silk
