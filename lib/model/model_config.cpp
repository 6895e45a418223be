#include "lib/model/model_config.h"

#include "lib/util/error.h"

namespace silk {

ModelConfig ModelConfig::Preset(const std::string& name, int d_in, int d_out) {
  ModelConfig c;
  c.preset = name;
  c.d_in = d_in;
  c.d_out = d_out;
  if (name == "tiny") {
    c.d_model = 64, c.layers = 2, c.heads = 4, c.d_ff = 256;
  } else if (name == "small") {
    c.d_model = 256, c.layers = 4, c.heads = 8, c.d_ff = 1024;
  } else if (name == "paper") {
    c.d_model = 1024, c.layers = 6, c.heads = 8, c.d_ff = 4096;
  } else {
    throw Error("unknown preset '" + name + "' (expected tiny, small or paper)");
  }
  return c;
}

void ModelConfig::Validate() const {
  if (d_model <= 0 || layers <= 0 || heads <= 0 || d_ff <= 0 || d_in <= 0 || d_out <= 0)
    throw Error("model sizes must be positive (d_model " + std::to_string(d_model) + ", layers " +
                std::to_string(layers) + ", heads " + std::to_string(heads) + ", d_ff " +
                std::to_string(d_ff) + ")");
  if (d_model % heads != 0)
    throw Error("d_model " + std::to_string(d_model) + " does not divide by " +
                std::to_string(heads) + " heads");
}

nlohmann::json ModelConfigJson(const ModelConfig& config) {
  nlohmann::json out = {{"preset", config.preset}};
  config.ForEachSize([&](const char* name, int value) { out[name] = value; });
  return out;
}

}  // namespace silk
