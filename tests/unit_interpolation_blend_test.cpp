// The interpolation blend's table, its JSON in a model file, and the blend of two pose rows
// (lib/fill/interpolation_blend.h).

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "lib/fill/interpolation_blend.h"
#include "lib/model/model_file.h"
#include "tests/test_util.h"

namespace silk {
namespace {

InterpolationBlend Table() {
  InterpolationBlend blend;
  blend.missing = {2, 5, 15};
  blend.weight = {0.6, 0.4, 0.1};
  return blend;
}

TEST(InterpolationBlend, WeightOfListedBetweenAndOutsideLengths) {
  const InterpolationBlend blend = Table();
  EXPECT_DOUBLE_EQ(blend.WeightFor(5), 0.4);
  EXPECT_DOUBLE_EQ(blend.WeightFor(1), 0.6);   // below the first: the first's
  EXPECT_DOUBLE_EQ(blend.WeightFor(10), 0.25);  // halfway between 5 and 15
  EXPECT_DOUBLE_EQ(blend.WeightFor(15), 0.1);
  EXPECT_DOUBLE_EQ(blend.WeightFor(16), 0.0);  // above the last: the model's own output
  EXPECT_DOUBLE_EQ(InterpolationBlend().WeightFor(5), 0.0);
}

TEST(InterpolationBlend, JsonRoundTripAndModelFileFillOptions) {
  const InterpolationBlend blend = Table();
  const InterpolationBlend back = InterpolationBlend::FromJson(blend.ToJson(), "x");
  EXPECT_EQ(back.missing, blend.missing);
  EXPECT_EQ(back.weight, blend.weight);

  ModelFile file = LoadModelFile(std::string(SILK_SOURCE_DIR) +
                                 "/models/silk-small-lafan1.safetensors");
  EXPECT_TRUE(InterpolationBlend::OfFillOptions(file.meta.fill_options, "m").empty() ||
              !file.meta.fill_options.empty());
  file.meta.fill_options = nlohmann::json::object();
  file.meta.fill_options["interpolation_blend"] = blend.ToJson();
  const std::string path = (test::FreshTestDir("interpolation_blend") / "m.safetensors").string();
  SaveModelFile(path, file);
  const ModelFile loaded = LoadModelFile(path);
  const InterpolationBlend stored =
      InterpolationBlend::OfFillOptions(loaded.meta.fill_options, path);
  EXPECT_EQ(stored.missing, blend.missing);
  EXPECT_EQ(stored.weight, blend.weight);
  // Without fill options the file has no blend.
  file.meta.fill_options = nlohmann::json::object();
  SaveModelFile(path, file);
  EXPECT_TRUE(LoadModelFile(path).meta.fill_options.empty());
}

TEST(InterpolationBlend, BadTablesAreRefusedInOneLine) {
  auto error_of = [](const nlohmann::json& j) {
    return test::ErrorOf([&] { InterpolationBlend::FromJson(j, "m.safetensors"); });
  };
  EXPECT_EQ(error_of(nlohmann::json::array()),
            "m.safetensors: the interpolation blend is not {\"missing\": [...], \"weight\": [...]}");
  EXPECT_EQ(error_of({{"missing", {5, 5}}, {"weight", {0.1, 0.2}}}),
            "m.safetensors: the interpolation blend has gap lengths that are not strictly "
            "ascending");
  EXPECT_EQ(error_of({{"missing", {0}}, {"weight", {0.1}}}),
            "m.safetensors: the interpolation blend has a gap length that is not an integer in "
            "1..100000");
  EXPECT_EQ(error_of({{"missing", {5}}, {"weight", {1.5}}}),
            "m.safetensors: the interpolation blend has a weight outside [0, 1]");
  EXPECT_EQ(error_of({{"missing", {5, 6}}, {"weight", {0.5}}}),
            "m.safetensors: the interpolation blend has 2 gap lengths but 1 weights");
}

TEST(InterpolationBlend, BlendsColumnsAndKeepsTheFacingAUnitVector) {
  // One joint: 4 trajectory + 9 joint values.
  PoseMatrix model = PoseMatrix::Zero(2, 13), interpolation = PoseMatrix::Zero(2, 13);
  model.row(0) << 0, 0, 1, 0, 1, 2, 3, 1, 0, 0, 0, 1, 0;
  interpolation.row(0) << 2, 4, 0, 1, 3, 2, 1, 1, 0, 0, 0, 1, 0;
  model.row(1) = model.row(0);
  interpolation.row(1) = model.row(0);
  PoseMatrix rows = model;
  BlendTowards(interpolation, 0.25, &rows);
  EXPECT_DOUBLE_EQ(rows(0, 0), 0.5);
  EXPECT_DOUBLE_EQ(rows(0, 1), 1.0);
  EXPECT_DOUBLE_EQ(rows(0, 4), 1.5);
  EXPECT_DOUBLE_EQ(rows(0, 6), 2.5);
  // Facing: 0.75 (1, 0) + 0.25 (0, 1), rescaled to unit length.
  EXPECT_NEAR(rows(0, 2), 0.75 / std::hypot(0.75, 0.25), 1e-15);
  EXPECT_NEAR(rows(0, 3), 0.25 / std::hypot(0.75, 0.25), 1e-15);
  EXPECT_TRUE(rows.row(1) == model.row(1));  // equal rows stay
  PoseMatrix unchanged = model;
  BlendTowards(interpolation, 0.0, &unchanged);
  EXPECT_TRUE(unchanged == model);
}

TEST(InterpolationBlend, FitTableKeepsZerosInsideAndDropsTrailingOnes) {
  std::vector<BlendFitRow> rows(4);
  rows[0].missing = 5, rows[0].weight = 0.3;
  rows[1].missing = 1, rows[1].weight = 0.5;
  rows[2].missing = 10, rows[2].weight = 0.0;
  rows[3].missing = 15, rows[3].weight = 0.1;
  BlendFitRow last;
  last.missing = 20;
  rows.push_back(last);
  const InterpolationBlend blend = BlendOfFit(rows);
  EXPECT_EQ(blend.missing, (std::vector<int>{1, 5, 10, 15}));
  EXPECT_EQ(blend.weight, (std::vector<double>{0.5, 0.3, 0.0, 0.1}));
}

}  // namespace
}  // namespace silk
