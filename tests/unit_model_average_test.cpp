// AverageModels (lib/model/model_average.h): the mean of checkpoints of one run, against a
// double reference, and the refusals of models that are not of one run.

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "lib/model/model_average.h"
#include "lib/model/model_file.h"
#include "lib/util/error.h"
#include "tests/test_util.h"

namespace silk {
namespace {

using nlohmann::json;

// A model of the sizes of test::SmallModelSizes with random weights (seeded) and fixed
// statistics: what two checkpoints of one run differ in.
ModelFile Checkpoint(int step, unsigned seed) {
  ModelFile model;
  model.meta.config = test::SmallModelSizes();
  model.meta.skeleton = {{"joints", {{{"name", "Hips"}, {"parent", -1}}}}};
  model.meta.feature_layout = {{"pelvis", 0}, {"velocity", "input"}};
  model.meta.training_step = step;
  model.meta.training_options = {{"lr_factor", 0.125}};
  std::mt19937 rng(seed);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  std::vector<float> w(12), b(4);
  for (float& v : w) v = normal(rng);
  for (float& v : b) v = normal(rng) * 1e-3f;
  model.tensors["input.weight"] = HostTensor({4, 3}, w);
  model.tensors["input.bias"] = HostTensor({4}, b);
  model.tensors[kNormInputMean] = HostTensor({3}, {1.f, 2.f, 3.f});
  model.tensors[kNormInputStd] = HostTensor({3}, {1.f, 1.f, 0.5f});
  model.tensors[kNormOutputMean] = HostTensor({2}, {0.f, -1.f});
  model.tensors[kNormOutputStd] = HostTensor({2}, {2.f, 3.f});
  return model;
}

std::string AverageError(const std::vector<ModelFile>& models) {
  std::vector<std::string> names;
  for (size_t i = 0; i < models.size(); ++i) names.push_back("m" + std::to_string(i));
  try {
    AverageModels(models, names);
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(AverageModels, IsTheMeanOfEveryWeightWithTheNewestMetadata) {
  const std::vector<ModelFile> models = {Checkpoint(1000, 1), Checkpoint(1500, 2),
                                         Checkpoint(1250, 3)};
  const ModelFile mean = AverageModels(models, {"a", "b", "c"});
  for (const char* name : {"input.weight", "input.bias"}) {
    const HostTensor& t = mean.tensors.at(name);
    ASSERT_EQ(t.shape, models[0].tensors.at(name).shape);
    for (size_t e = 0; e < t.data.size(); ++e) {
      double sum = 0;
      for (const ModelFile& m : models) sum += m.tensors.at(name).data[e];
      EXPECT_EQ(t.data[e], static_cast<float>(sum / 3.0)) << name << " " << e;
    }
  }
  EXPECT_EQ(mean.tensors.at(kNormInputStd), models[0].tensors.at(kNormInputStd));
  EXPECT_EQ(mean.meta.training_step, 1500);
  EXPECT_EQ(mean.meta.training_options.at("averaged_steps"), json({1000, 1500, 1250}));
  EXPECT_EQ(mean.meta.training_options.at("lr_factor"), 0.125);
}

TEST(AverageModels, OfCopiesIsTheModel) {
  const ModelFile model = Checkpoint(700, 9);
  const ModelFile mean = AverageModels({model, model, model, model}, {"a", "b", "c", "d"});
  for (const auto& [name, tensor] : model.tensors) EXPECT_EQ(mean.tensors.at(name), tensor) << name;
}

TEST(AverageModels, RefusesModelsThatAreNotOfOneRun) {
  EXPECT_NE(AverageError({Checkpoint(1, 1)}).find("at least two"), std::string::npos);
  ModelFile other_stats = Checkpoint(2, 2);
  other_stats.tensors[kNormOutputStd].data[1] = 3.5f;
  EXPECT_NE(AverageError({Checkpoint(1, 1), other_stats})
                .find("m1: normalisation statistics norm.output_std differ"),
            std::string::npos);
  ModelFile other_shape = Checkpoint(2, 2);
  other_shape.tensors["input.bias"] = HostTensor({2, 2}, {0.f, 0.f, 0.f, 0.f});
  EXPECT_NE(AverageError({Checkpoint(1, 1), other_shape})
                .find("m1: tensor input.bias is (2, 2), in m0 (4)"),
            std::string::npos);
  ModelFile missing = Checkpoint(2, 2);
  missing.tensors.erase("input.bias");
  missing.tensors["input.bias2"] = HostTensor({4}, {0.f, 0.f, 0.f, 0.f});
  EXPECT_NE(AverageError({Checkpoint(1, 1), missing}).find("m1: no tensor input.bias"),
            std::string::npos);
  ModelFile wider = Checkpoint(2, 2);
  wider.meta.config.d_ff *= 2;
  EXPECT_NE(AverageError({Checkpoint(1, 1), wider}).find("m1: d_ff"), std::string::npos);
  ModelFile layout = Checkpoint(2, 2);
  layout.meta.feature_layout["velocity"] = "full";
  EXPECT_NE(AverageError({Checkpoint(1, 1), layout}), "(no error)");
}

}  // namespace
}  // namespace silk
