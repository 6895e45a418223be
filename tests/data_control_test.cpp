// Animator control on real LaFAN1 data: foot contacts of a walk, foot lock lowering
// the foot skate of a fill, and fine-tunes (--init-from) that start from exactly the function of
// a model without the known-mask inputs, or of the shipped model, and then train with keys and
// root paths.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "dataio/bvh.h"
#include "dataio/features.h"
#include "lib/fill/inbetweener.h"
#include "lib/model/model_file.h"
#include "lib/model/model_io.h"
#include "lib/train/trainer.h"
#include "lib/util/error.h"
#include "lib/util/sha256.h"
#include "lib/windows/contacts.h"
#include "lib/fill/fill_clip.h"
#include "lib/windows/gaps.h"

namespace silk {
namespace {

namespace fs = std::filesystem;

const std::string kLafan = std::string(SILK_SHARED_DATA) + "/lafan1/";
const std::string kShipped = std::string(SILK_SOURCE_DIR) + "/models/silk-small-lafan1.safetensors";
const std::string kExample = std::string(SILK_SOURCE_DIR) + "/tests/data/example.bvh";
const std::string kTmp = std::string(SILK_TEST_TMP) + "/data_control/";

std::vector<Vec3> FootTrack(const PoseMatrix& poses, int joints, int foot, int first, int count) {
  std::vector<Vec3> track;
  for (int f = first; f < first + count; ++f)
    track.push_back(WorldJointPosition(poses.row(f).data(), joints, foot));
  return track;
}

TEST(ControlContacts, WalkHasAlternatingPlantedFeet) {
  const Motion motion = ReadBvhFile(kLafan + "walk4_subject1.bvh");
  const std::vector<int> feet = FindFootJoints(motion.skeleton);
  ASSERT_EQ(feet.size(), 2u);
  EXPECT_EQ(motion.skeleton.joints[feet[0]].name, "LeftFoot");
  EXPECT_EQ(motion.skeleton.joints[feet[1]].name, "RightFoot");
  const PoseMatrix poses = PosesOf(motion, DetectFeatureRig(motion));
  const int joints = motion.skeleton.joint_count();
  const int frames = 1500;
  for (int foot : feet) {
    const std::vector<Vec3> track = FootTrack(poses, joints, foot, 0, frames);
    const std::vector<char> contact = DetectContacts(track, ContactThresholds());
    const int planted = static_cast<int>(std::count(contact.begin(), contact.end(), 1));
    int runs = 0;
    for (int t = 1; t < frames; ++t) runs += contact[t] && !contact[t - 1];
    // A walk: each foot on the ground a good part of the time, in many separate steps.
    EXPECT_GT(planted, frames / 5) << motion.skeleton.joints[foot].name;
    EXPECT_LT(planted, frames * 9 / 10) << motion.skeleton.joints[foot].name;
    EXPECT_GT(runs, 15) << motion.skeleton.joints[foot].name;
    for (int t = 0; t < frames; ++t) {
      if (contact[t]) {
        EXPECT_LT(track[t].y(), ContactThresholds().height);
      }
    }
  }
}

// Mean horizontal speed of the feet of `filled` over the gap frames where `truth` has the foot
// in contact (the eval's foot-skate metric on poses).
double FootSkate(const PoseMatrix& truth, const PoseMatrix& filled, int joints,
                 const std::vector<int>& feet, const std::vector<Gap>& gaps, int* count) {
  double sum = 0;
  *count = 0;
  for (const Gap& gap : gaps)
    for (int foot : feet) {
      const std::vector<char> contact =
          DetectContacts(FootTrack(truth, joints, foot, gap.a, gap.b - gap.a), ContactThresholds());
      for (int f = gap.a + 1; f < gap.b; ++f) {
        if (!contact[f - gap.a]) continue;
        const Vec3 p = WorldJointPosition(filled.row(f - 1).data(), joints, foot);
        const Vec3 q = WorldJointPosition(filled.row(f).data(), joints, foot);
        sum += std::hypot(q.x() - p.x(), q.z() - p.z());
        ++*count;
      }
    }
  return *count ? sum / *count : 0;
}

TEST(ControlFootLock, LowersTheSkateOfTheShippedModelOnAWalk) {
  const Motion motion = ReadBvhFile(kLafan + "walk4_subject1.bvh");
  const int joints = motion.skeleton.joint_count();
  Inbetweener model(kShipped);
  const PoseMatrix truth = PosesOf(motion, model.rig());
  std::vector<Gap> gaps;
  for (int a = 20; a + 31 < 1500; a += 60) gaps.push_back({a, a + 31});
  FillControl lock;
  lock.feet = FindFootJoints(motion.skeleton);
  lock.parents = JointParents(motion.skeleton);
  PoseMatrix plain = truth, locked = truth, interp = truth, interp_locked = truth;
  FillPoses(&plain, motion.fps(), gaps, model.Filler());
  FillPoses(&locked, motion.fps(), gaps, model.Filler(), lock);
  FillPoses(&interp, motion.fps(), gaps, InterpolationFiller());
  FillPoses(&interp_locked, motion.fps(), gaps, InterpolationFiller(), lock);
  int count = 0;
  const double truth_skate = FootSkate(truth, truth, joints, lock.feet, gaps, &count);
  const double plain_skate = FootSkate(truth, plain, joints, lock.feet, gaps, &count);
  const double locked_skate = FootSkate(truth, locked, joints, lock.feet, gaps, &count);
  const double interp_skate = FootSkate(truth, interp, joints, lock.feet, gaps, &count);
  const double interp_locked_skate =
      FootSkate(truth, interp_locked, joints, lock.feet, gaps, &count);
  std::printf(
      "foot skate over %d contact frames of %zu 30-frame gaps (cm/frame): truth %.3f, "
      "interpolation %.3f (+ foot lock %.3f), model %.3f (+ foot lock %.3f)\n",
      count, gaps.size(), truth_skate, interp_skate, interp_locked_skate, plain_skate,
      locked_skate);
  ASSERT_GT(count, 200);
  EXPECT_LT(truth_skate, ContactThresholds().speed);
  EXPECT_GT(plain_skate, truth_skate);
  EXPECT_LT(locked_skate, 0.8 * plain_skate);
  EXPECT_LE(interp_locked_skate, interp_skate);
  // Outside the gaps nothing changed.
  for (int f = 0; f <= 20; ++f) EXPECT_EQ(locked.row(f), truth.row(f));
}

// A tiny LaFAN1 model without the known-mask inputs, as any model trained without control is,
// trained for 3 steps into kTmp + name; returns its options.
TrainOptions TrainModelWithoutMask(const std::string& name = "without_mask.safetensors") {
  fs::create_directories(kTmp);
  TrainOptions o;
  o.data = {kLafan + "walk4_subject1.bvh", kLafan + "push1_subject2.bvh"};
  o.validation_takes = std::vector<std::string>{};
  o.sizes = ModelConfig::Preset("tiny", 1, 1);
  o.batch = 4;
  o.steps = 3;
  o.warmup = 2;
  o.quiet = true;
  o.out = kTmp + name;
  for (const char* suffix : {"", ".resume", ".log.csv"}) fs::remove_all(o.out + suffix);
  Train(o);
  return o;
}

// A fine-tune with keys and root paths from the model file `from` on two LaFAN1 takes, run to
// its step 0 (no step: the checkpoint is the starting point) into kTmp + name.
TrainOptions StartFineTune(const std::string& from, int64_t from_step, const std::string& name) {
  fs::create_directories(kTmp);
  TrainOptions o;
  o.data = {kLafan + "walk4_subject1.bvh", kLafan + "push1_subject2.bvh"};
  o.validation_takes = std::vector<std::string>{};
  o.init_from = from;
  o.extra_keys = 0.5;
  o.known_root = 0.3;
  o.batch = 4;
  o.steps = from_step;
  o.quiet = true;
  o.out = kTmp + name;
  for (const char* suffix : {"", ".resume", ".log.csv"}) fs::remove_all(o.out + suffix);
  Train(o);
  return o;
}

TEST(ControlFineTune, StartsFromTheFunctionOfAModelWithoutTheMaskThenTrainsWithKeys) {
  const std::string old_path = TrainModelWithoutMask().out;
  const ModelFile old = LoadModelFile(old_path);
  ASSERT_FALSE(DataOptionsOf(old.meta).known_mask);
  TrainOptions o = StartFineTune(old_path, old.meta.training_step, "start.safetensors");
  const ModelFile start = LoadModelFile(o.out);
  EXPECT_EQ(start.meta.training_step, old.meta.training_step);
  EXPECT_EQ(start.meta.config.d_in, old.meta.config.d_in + kControlColumns);
  EXPECT_EQ(start.meta.feature_layout.at("known_mask"), true);
  // The new columns of the input projection are zero, the old ones the old model's weights.
  const HostTensor& w_new = start.tensors.at("inp.weight");
  const HostTensor& w_old = old.tensors.at("inp.weight");
  const int64_t d_new = start.meta.config.d_in, d_old = old.meta.config.d_in;
  for (int64_t r = 0; r < old.meta.config.d_model; ++r)
    for (int64_t c = 0; c < d_new; ++c)
      ASSERT_EQ(w_new.data[r * d_new + c], c < d_old ? w_old.data[r * d_old + c] : 0.0f);

  // Unconditioned, both models fill the same.
  const Motion motion = ReadBvhFile(kExample);
  Inbetweener old_model(old_path), new_model(o.out);
  const std::vector<GapWindow> windows =
      GapWindowsOf(motion, old_model.rig(), {Gap{100, 130}, Gap{200, 215}});
  std::vector<PoseMatrix> a, b;
  old_model.Predict(windows, &a);
  new_model.Predict(windows, &b);
  double worst = 0;
  for (size_t i = 0; i < a.size(); ++i)
    worst = std::max(worst, (a[i] - b[i]).cwiseAbs().maxCoeff());
  std::printf("largest difference, old model vs. fine-tune start: %.3g\n", worst);
  EXPECT_EQ(worst, 0.0);  // the zero columns add exact zeros to the same sums

  // Two steps with keys and root paths; the model then takes them.
  o.steps = old.meta.training_step + 2;
  o.out = kTmp + "tuned.safetensors";
  for (const char* suffix : {"", ".resume", ".log.csv"}) fs::remove_all(o.out + suffix);
  const TrainResult result = Train(o);
  EXPECT_EQ(result.step, old.meta.training_step + 2);
  EXPECT_TRUE(std::isfinite(result.last_loss));
  const ModelFile tuned = LoadModelFile(o.out);
  EXPECT_EQ(tuned.meta.training_options.at("extra_keys"), 0.5);
  EXPECT_EQ(tuned.meta.training_options.at("init_from_step"), old.meta.training_step);
  Inbetweener tuned_model(o.out);
  FillControl control;
  control.keys = {115};
  control.root = true;
  const std::vector<GapWindow> keyed =
      GapWindowsOf(motion, tuned_model.rig(), {Gap{100, 130}}, control);
  std::vector<PoseMatrix> c;
  tuned_model.Predict(keyed, &c);
  const PoseMatrix truth = PosesOf(motion, tuned_model.rig());
  EXPECT_EQ(c[0].row(115 - 101), truth.row(115));
  for (int f = 101; f < 130; ++f)
    for (int k = 0; k < 4; ++k) EXPECT_EQ(c[0](f - 101, k), truth(f, k));
  // The model without the mask refuses keys.
  std::vector<PoseMatrix> d;
  try {
    old_model.Predict(keyed, &d);
    ADD_FAILURE() << "the model without the mask took keys";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("no known-mask inputs"), std::string::npos);
  }
}

// silk train --init-from the shipped model (as models/README.md's "Continue training" says):
// the fine-tune's step 0 fills exactly as the shipped file, with and without keys.
TEST(ControlFineTune, StartsFromTheShippedFunction) {
  const ModelFile shipped = LoadModelFile(kShipped);
  const TrainOptions o =
      StartFineTune(kShipped, shipped.meta.training_step, "shipped_start.safetensors");
  const ModelFile start = LoadModelFile(o.out);
  EXPECT_EQ(start.meta.training_step, shipped.meta.training_step);
  EXPECT_EQ(start.meta.feature_layout.at("known_mask"), true);
  const bool shipped_has_mask = DataOptionsOf(shipped.meta).known_mask;
  EXPECT_EQ(start.meta.config.d_in,
            shipped.meta.config.d_in + (shipped_has_mask ? 0 : kControlColumns));
  const Motion motion = ReadBvhFile(kExample);
  Inbetweener shipped_model(kShipped), start_model(o.out);
  // The network's function: the shipped file's interpolation blend is not carried over.
  shipped_model.set_interpolation_blend(false);
  std::vector<FillControl> controls(1);
  if (shipped_has_mask) {
    controls.push_back(FillControl{});
    controls.back().keys = {115};
    controls.back().root = true;
  }
  for (const FillControl& control : controls) {
    const std::vector<GapWindow> windows =
        GapWindowsOf(motion, shipped_model.rig(), {Gap{100, 130}, Gap{200, 215}}, control);
    std::vector<PoseMatrix> a, b;
    shipped_model.Predict(windows, &a);
    start_model.Predict(windows, &b);
    for (size_t i = 0; i < a.size(); ++i) EXPECT_EQ(a[i], b[i]) << i;
  }
}

}  // namespace
}  // namespace silk

namespace silk {
namespace {

// --init-from MODEL with MODEL.resume next to it at the same step: the fine-tune continues
// that run's AdamW (moments of the old columns copied, the new columns' zero, the same step).
TEST(ControlFineTune, ContinuesTheOptimiserOfTheRunItStartsFrom) {
  const TrainOptions o = TrainModelWithoutMask("base.safetensors");
  TrainOptions f = o;
  f.init_from = o.out;
  f.extra_keys = 0.5;
  f.out = kTmp + "continued.safetensors";
  for (const char* suffix : {"", ".resume", ".log.csv"}) fs::remove_all(f.out + suffix);
  Train(f);  // no step: the checkpoint is the starting point
  const ResumeFile base = LoadResumeFile(ResumePathOf(o.out));
  const ResumeFile continued = LoadResumeFile(ResumePathOf(f.out));
  EXPECT_EQ(continued.state.at("adam_step"), 3);
  const std::vector<float>& m0 = base.tensors.at("adam.m").data;
  const std::vector<float>& m1 = continued.tensors.at("adam.m").data;
  const int d_model = 64, old_in = InputFeatureCount(22, {}), new_in = old_in + kControlColumns;
  ASSERT_EQ(m1.size(), m0.size() + static_cast<size_t>(d_model) * kControlColumns);
  // inp.weight is the first parameter: row by row, the old columns then three zeros.
  for (int r = 0; r < d_model; ++r)
    for (int c = 0; c < new_in; ++c)
      ASSERT_EQ(m1[r * new_in + c], c < old_in ? m0[r * old_in + c] : 0.0f) << r << " " << c;
  // Everything after it is the same.
  const size_t tail = m0.size() - static_cast<size_t>(d_model) * old_in;
  for (size_t i = 0; i < tail; ++i)
    ASSERT_EQ(m1[m1.size() - tail + i], m0[m0.size() - tail + i]) << i;
  EXPECT_NE(std::count(m0.begin(), m0.end(), 0.0f), static_cast<long>(m0.size()));
  // Resumed (without --init-from, as the CLI asks), it still records where it started.
  TrainOptions r = f;
  r.init_from.clear();
  r.resume = true;
  r.steps = 4;
  Train(r);
  const ModelFile resumed = LoadModelFile(f.out);
  EXPECT_EQ(resumed.meta.training_step, 4);
  EXPECT_EQ(resumed.meta.training_options.at("init_from"), fs::path(o.out).filename().string());
  EXPECT_EQ(resumed.meta.training_options.at("init_from_sha256"), Sha256HexOfFile(o.out));
  EXPECT_EQ(resumed.meta.training_options.at("init_from_step"), 3);
}

}  // namespace
}  // namespace silk
