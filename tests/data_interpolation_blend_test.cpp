// The interpolation blend with the shipped model on a LaFAN1 validation take: the fit lowers
// the error where it keeps a weight, and a model file that carries the blend fills exactly as
// the model's own output blended by hand (lib/fill/interpolation_blend.h, inbetweener.h).

#include <gtest/gtest.h>

#include <cstdio>
#include <string>
#include <vector>

#include "dataio/bvh.h"
#include "dataio/features.h"
#include "lib/fill/inbetweener.h"
#include "lib/fill/interpolation_blend.h"
#include "lib/model/model_file.h"
#include "lib/windows/gaps.h"
#include "tests/test_util.h"

namespace silk {
namespace {

const std::string kModel = std::string(SILK_SOURCE_DIR) + "/models/silk-small-lafan1.safetensors";
const std::string kTake = std::string(SILK_SHARED_DATA) + "/lafan1/walk4_subject1.bvh";

TEST(InterpolationBlendFit, KeptWeightsLowerTheErrorAndTheRawModelIsUntouched) {
  Inbetweener model(kModel);
  const std::vector<Motion> takes = {ReadBvhFile(kTake)};
  BlendFitOptions options;
  options.lengths = {3, 5, 30};
  options.offset = 120;
  const std::vector<BlendFitRow> rows = FitInterpolationBlend(model, takes, options);
  ASSERT_EQ(rows.size(), 3u);
  for (const BlendFitRow& row : rows) {
    std::printf("  gap %d: %d windows, weight %.3f, model %.3f, interpolation %.3f, blended %.3f\n",
                row.missing, row.windows, row.weight, row.model_error, row.interpolation_error,
                row.blended_error);
    EXPECT_GT(row.windows, 30);
    EXPECT_GE(row.weight, 0.0);
    EXPECT_LE(row.weight, 1.0);
    EXPECT_GT(row.model_error, 0.0);
    EXPECT_GT(row.interpolation_error, 0.0);
    if (row.weight > 0) {
      EXPECT_LT(row.blended_error, row.model_error);
    } else {
      EXPECT_EQ(row.blended_error, row.model_error);
    }
  }
  // At 3 frames interpolation is nearly right: the fit leans on it.
  EXPECT_GT(rows[0].weight, 0.2);
}

TEST(InterpolationBlendFit, AModelFileWithTheBlendFillsAsItsOutputBlendedByHand) {
  ModelFile file = LoadModelFile(kModel);
  InterpolationBlend blend;
  blend.missing = {5, 15};
  blend.weight = {0.5, 0.2};
  file.meta.fill_options["interpolation_blend"] = blend.ToJson();
  const std::string blended_path =
      (test::FreshTestDir("interpolation_blend_fill") / "blended.safetensors").string();
  SaveModelFile(blended_path, file);

  const Motion take = ReadBvhFile(kTake);
  Inbetweener raw(kModel);
  raw.set_interpolation_blend(false);  // the shipped file's own blend
  Inbetweener blended(blended_path);
  ASSERT_TRUE(blended.interpolation_blend_on());
  const PoseMatrix poses = PosesOf(take, raw.rig());
  // Gaps of 5, 10 (between: weight 0.35), 15 and 20 (above the table: the raw model) frames,
  // and one 5-frame gap with a key (not blended).
  const std::vector<Gap> gaps = {{100, 106}, {200, 211}, {300, 316}, {400, 421}};
  std::vector<GapWindow> windows = GapWindowsOf(poses, take.fps(), gaps);
  FillControl keyed;
  keyed.keys = {503};
  windows.push_back(GapWindowsOf(poses, take.fps(), {{500, 506}}, keyed)[0]);
  std::vector<PoseMatrix> raw_rows, blended_rows, interp_rows(windows.size());
  raw.Predict(windows, &raw_rows);
  blended.Predict(windows, &blended_rows);
  InterpolationFiller()(windows, &interp_rows);
  const double weights[] = {0.5, 0.35, 0.2, 0.0, 0.0};
  for (size_t i = 0; i < windows.size(); ++i) {
    PoseMatrix expected = raw_rows[i];
    if (weights[i] > 0) BlendTowards(interp_rows[i], weights[i], &expected);
    EXPECT_LT((blended_rows[i] - expected).cwiseAbs().maxCoeff(), 1e-9) << "window " << i;
    if (weights[i] > 0) EXPECT_GT((blended_rows[i] - raw_rows[i]).cwiseAbs().maxCoeff(), 1e-3);
  }
  // Turned off, the file with the blend fills as the raw model.
  blended.set_interpolation_blend(false);
  std::vector<PoseMatrix> off_rows;
  blended.Predict(windows, &off_rows);
  for (size_t i = 0; i < windows.size(); ++i)
    EXPECT_LT((off_rows[i] - raw_rows[i]).cwiseAbs().maxCoeff(), 1e-9) << "window " << i;
}

}  // namespace
}  // namespace silk
