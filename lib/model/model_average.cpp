#include "lib/model/model_average.h"

#include <cstddef>

#include "lib/util/error.h"

namespace silk {
namespace {

std::string ShapeText(const std::vector<int64_t>& shape) {
  std::string text = "(";
  for (size_t i = 0; i < shape.size(); ++i) text += (i ? ", " : "") + std::to_string(shape[i]);
  return text + ")";
}

bool IsStatistic(const std::string& name) { return name.rfind("norm.", 0) == 0; }

// Throws "NAME: ..." where `model` cannot be averaged with `first` (named `first_name`).
void CheckSameRun(const ModelFile& first, const std::string& first_name, const ModelFile& model,
                  const std::string& name) {
  std::vector<int> sizes;
  first.meta.config.ForEachSize([&](const char*, int value) { sizes.push_back(value); });
  size_t i = 0;
  model.meta.config.ForEachSize([&](const char* size, int value) {
    if (value != sizes[i++])
      throw Error(name + ": " + size + " " + std::to_string(value) + ", " + first_name + " has " +
                  std::to_string(sizes[i - 1]));
  });
  CheckCompatible(first.meta, model.meta.skeleton, model.meta.feature_layout, name, first_name);
  if (first.tensors.size() != model.tensors.size())
    throw Error(name + ": " + std::to_string(model.tensors.size()) + " tensors, " + first_name +
                " has " + std::to_string(first.tensors.size()));
  for (const auto& [tensor_name, tensor] : first.tensors) {
    const auto found = model.tensors.find(tensor_name);
    if (found == model.tensors.end())
      throw Error(name + ": no tensor " + tensor_name + " (" + first_name + " has it)");
    if (found->second.shape != tensor.shape)
      throw Error(name + ": tensor " + tensor_name + " is " + ShapeText(found->second.shape) +
                  ", in " + first_name + " " + ShapeText(tensor.shape));
    if (IsStatistic(tensor_name) && !(found->second == tensor))
      throw Error(name + ": normalisation statistics " + tensor_name + " differ from " +
                  first_name + "'s (not a checkpoint of the same run)");
  }
}

}  // namespace

ModelFile AverageModels(const std::vector<ModelFile>& models,
                        const std::vector<std::string>& names) {
  if (models.size() < 2) throw Error("averaging needs at least two models");
  if (names.size() != models.size()) throw Error("AverageModels: one name per model");
  size_t newest = 0;
  for (size_t i = 0; i < models.size(); ++i) {
    if (i > 0) CheckSameRun(models[0], names[0], models[i], names[i]);
    if (models[i].meta.training_step > models[newest].meta.training_step) newest = i;
  }
  ModelFile mean;
  mean.meta = models[newest].meta;
  mean.meta.fill_options = nlohmann::json::object();  // fit for other weights than the mean's
  nlohmann::json steps = nlohmann::json::array();
  for (const ModelFile& m : models) steps.push_back(m.meta.training_step);
  mean.meta.training_options["averaged_steps"] = steps;
  const double count = static_cast<double>(models.size());
  for (const auto& [tensor_name, tensor] : models[0].tensors) {
    if (IsStatistic(tensor_name)) {
      mean.tensors.emplace(tensor_name, tensor);
      continue;
    }
    std::vector<double> sum(tensor.data.size(), 0.0);
    for (const ModelFile& m : models) {
      const std::vector<float>& data = m.tensors.at(tensor_name).data;
      for (size_t e = 0; e < sum.size(); ++e) sum[e] += data[e];
    }
    std::vector<float> values(sum.size());
    for (size_t e = 0; e < sum.size(); ++e) values[e] = static_cast<float>(sum[e] / count);
    mean.tensors.emplace(tensor_name, HostTensor(tensor.shape, std::move(values)));
  }
  return mean;
}

}  // namespace silk
