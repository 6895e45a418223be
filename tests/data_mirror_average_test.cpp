// The mirror average (docs/fill.md, "Mirror average") on real motion: the shipped model's gaps
// in a held-out LaFAN1 take (walk4_subject1, a validation take of its training). The averaged
// fill is the mean of the fill and of the mirrored clip's fill mirrored back (so the mirrored
// windows the Inbetweener builds are the windows of the mirrored clip, velocities included);
// keys stay exact; a window with a given root path is filled once; and here, as on the
// validation windows, the average is closer to the truth than one fill.

#include <gtest/gtest.h>

#include <cstdio>
#include <string>
#include <vector>

#include "dataio/bvh.h"
#include "dataio/features.h"
#include "dataio/mirror.h"
#include "lib/fill/inbetweener.h"
#include "lib/fill/fill_clip.h"
#include "lib/windows/gaps.h"

namespace silk {
namespace {

const std::string kTake = std::string(SILK_SHARED_DATA) + "/lafan1/walk4_subject1.bvh";
const std::string kShipped = std::string(SILK_SOURCE_DIR) + "/models/silk-small-lafan1.safetensors";

PoseMatrix Mirrored(const MirrorMap& map, const FeatureRig& rig, const PoseMatrix& poses) {
  PoseMatrix out(poses.rows(), poses.cols());
  for (int f = 0; f < poses.rows(); ++f)
    MirrorPose(map, rig, poses.row(f).data(), out.row(f).data());
  return out;
}

std::vector<Gap> GapsOfLength(int length, int frame_count) {
  std::vector<Gap> gaps;
  for (int a = 20; a + length + 1 < frame_count && gaps.size() < 12; a += 400)
    gaps.push_back(Gap{a, a + length + 1});
  return gaps;
}

// Mean distance (file units) of the generated joints from the truth over every generated frame.
double MeanJointError(const std::vector<PoseMatrix>& generated, const PoseMatrix& truth,
                      const std::vector<Gap>& gaps, int joints) {
  double sum = 0;
  long count = 0;
  for (size_t g = 0; g < gaps.size(); ++g)
    for (int m = 0; m < generated[g].rows(); ++m)
      for (int j = 0; j < joints; ++j) {
        sum += (WorldJointPosition(generated[g].row(m).data(), joints, j) -
                WorldJointPosition(truth.row(gaps[g].a + 1 + m).data(), joints, j))
                   .norm();
        ++count;
      }
  return sum / count;
}

TEST(MirrorAverage, IsTheMeanOfTheFillAndTheMirroredClipsFillMirroredBack) {
  Inbetweener model(kShipped);
  // The average of the network's two fills: without the blend applied after it.
  model.set_interpolation_blend(false);
  const Motion motion = ReadBvhFile(kTake);
  const FeatureRig rig = model.rig();
  const PoseMatrix poses = PosesOf(motion, rig);
  const MirrorMap map = MirrorMapOf(motion.skeleton, rig);
  const double fps = motion.fps();
  const int joints = motion.skeleton.joint_count();
  EXPECT_FALSE(model.mirror_average());  // off unless set (silk fill and eval set it)
  for (int length : {5, 15, 30}) {
    const std::vector<Gap> gaps = GapsOfLength(length, static_cast<int>(poses.rows()));
    std::vector<PoseMatrix> one, mirrored, averaged;
    model.set_mirror_average(std::nullopt);
    model.Predict(GapWindowsOf(poses, fps, gaps), &one);
    model.Predict(GapWindowsOf(Mirrored(map, rig, poses), fps, gaps), &mirrored);
    model.set_mirror_average(map);
    model.Predict(GapWindowsOf(poses, fps, gaps), &averaged);
    ASSERT_EQ(averaged.size(), gaps.size());
    double largest = 0;
    for (size_t g = 0; g < gaps.size(); ++g) {
      const PoseMatrix back = Mirrored(map, rig, mirrored[g]);
      const PoseMatrix mean = 0.5 * (one[g] + back);
      ASSERT_EQ(averaged[g].rows(), length);
      largest = std::max(largest, (averaged[g] - mean).cwiseAbs().maxCoeff());
      EXPECT_GT((one[g] - back).cwiseAbs().maxCoeff(), 1e-3);  // the two fills do differ
    }
    EXPECT_LT(largest, 1e-4) << length;  // float32 forward passes in other batches
    const double single = MeanJointError(one, poses, gaps, joints);
    const double mean = MeanJointError(averaged, poses, gaps, joints);
    std::printf(
        "%d frames, %zu gaps: mean joint error %.3f (one fill) -> %.3f cm (mirror average)\n",
        length, gaps.size(), single, mean);
    EXPECT_LT(mean, single) << length;
  }
}

TEST(MirrorAverage, KeepsKeysExactlyAndFillsAGivenRootPathOnce) {
  Inbetweener model(kShipped);
  ASSERT_TRUE(model.known_mask());
  const Motion motion = ReadBvhFile(kTake);
  const FeatureRig rig = model.rig();
  const PoseMatrix poses = PosesOf(motion, rig);
  const MirrorMap map = MirrorMapOf(motion.skeleton, rig);
  const std::vector<Gap> gaps = {Gap{100, 131}, Gap{500, 531}};
  FillControl keys;
  keys.keys = {110, 520};
  std::vector<PoseMatrix> averaged;
  model.set_mirror_average(map);
  model.Predict(GapWindowsOf(poses, motion.fps(), gaps, keys), &averaged);
  for (size_t g = 0; g < gaps.size(); ++g) {
    const int key = keys.keys[g], row = key - gaps[g].a - 1;
    for (int c = 0; c < poses.cols(); ++c)
      EXPECT_EQ(averaged[g](row, c), poses(key, c)) << "gap " << g << " value " << c;
  }

  FillControl root;
  root.root = true;
  std::vector<PoseMatrix> once, with_average;
  model.set_mirror_average(std::nullopt);
  model.Predict(GapWindowsOf(poses, motion.fps(), gaps, root), &once);
  model.set_mirror_average(map);
  model.Predict(GapWindowsOf(poses, motion.fps(), gaps, root), &with_average);
  for (size_t g = 0; g < gaps.size(); ++g) EXPECT_EQ(with_average[g], once[g]) << g;
}

}  // namespace
}  // namespace silk
