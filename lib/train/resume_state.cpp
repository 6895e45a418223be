#include "lib/train/resume_state.h"

#include <sstream>

#include "lib/compute/dropout.h"
#include "lib/util/error.h"

namespace silk {

nlohmann::json ResumeStateJson(const ResumeState& state) {
  std::ostringstream rng_text;
  rng_text << state.rng;
  nlohmann::json json = {{"config", state.config},
                         {"feature_layout", state.feature_layout},
                         {"rng", rng_text.str()},
                         {"sampler_epoch", state.sampler.epoch},
                         {"sampler_index", state.sampler.index},
                         {"max_missing", state.max_missing},
                         {"mirror", state.mirror},
                         {"gap_draw", GapDrawName(state.gap_draw)},
                         {"dropout", state.dropout},
                         {"validation_loss", state.validation_loss},
                         {"validation_position_error", state.validation_position_error},
                         {"elapsed_seconds", state.elapsed_seconds}};
  if (state.seed) json["seed"] = *state.seed;
  if (state.adam_step) json["adam_step"] = *state.adam_step;
  return json;
}

ResumeState ParseResumeState(const nlohmann::json& state, const std::string& resume_path) {
  using Json = nlohmann::json;
  const auto damaged = [&](const std::string& what) {
    return Error(resume_path + ": " + what + " (a damaged resume file)");
  };
  if (!state.is_object()) throw damaged("the state is not a JSON object");
  // Every key's type first, in this order, so that the first bad key is the one named.
  struct Key {
    const char* name;
    bool required;
    bool (*ok)(const Json&);
    const char* type;
  };
  const Key keys[] = {
      {"config", true, [](const Json& v) { return v.is_object(); }, "an object"},
      {"feature_layout", true, [](const Json& v) { return !v.is_null(); }, "a layout"},
      {"rng", true, [](const Json& v) { return v.is_string(); }, "a string"},
      {"sampler_epoch", true, [](const Json& v) { return v.is_number_unsigned(); },
       "a non-negative integer"},
      {"sampler_index", true, [](const Json& v) { return v.is_number_unsigned(); },
       "a non-negative integer"},
      {"max_missing", false, [](const Json& v) { return v.is_number_integer(); }, "an integer"},
      {"mirror", false, [](const Json& v) { return v.is_boolean(); }, "true or false"},
      {"gap_draw", false,
       [](const Json& v) {
         return v == GapDrawName(GapDraw::kUniform) || v == GapDrawName(GapDraw::kInverse);
       },
       "\"uniform\" or \"inverse\""},
      {"dropout", false,
       [](const Json& v) { return v.is_number() && IsDropoutProbability(v.get<double>()); },
       "a probability in [0, 1)"},
      {"seed", false, [](const Json& v) { return v.is_number_unsigned(); },
       "a non-negative integer"},
      {"adam_step", false, [](const Json& v) { return v.is_number_integer(); }, "an integer"},
      {"validation_loss", false, [](const Json& v) { return v.is_number(); }, "a number"},
      {"validation_position_error", false, [](const Json& v) { return v.is_number(); }, "a number"},
      {"elapsed_seconds", false, [](const Json& v) { return v.is_number(); }, "a number"}};
  for (const Key& key : keys) {
    if (!state.contains(key.name)) {
      if (key.required) throw damaged(std::string(key.name) + " is missing");
      continue;
    }
    const Json& value = state.at(key.name);
    if (!key.ok(value))
      throw damaged(std::string(key.name) + " " + value.dump() + " is not " + key.type);
  }

  ResumeState s;
  s.config = state.at("config");
  s.feature_layout = state.at("feature_layout");
  std::istringstream rng_text(state.at("rng").get<std::string>());
  if (!(rng_text >> s.rng)) throw damaged("rng is not a generator state");
  s.sampler = {state.at("sampler_epoch").get<uint64_t>(),
               state.at("sampler_index").get<uint64_t>()};
  s.max_missing = state.value("max_missing", kMaxMissing);
  s.mirror = state.value("mirror", false);
  s.gap_draw = ParseGapDraw(state.value("gap_draw", std::string(GapDrawName(GapDraw::kUniform))));
  s.dropout = state.value("dropout", 0.0);
  if (state.contains("seed")) s.seed = state.at("seed").get<uint64_t>();
  if (state.contains("adam_step")) s.adam_step = state.at("adam_step").get<int64_t>();
  s.validation_loss = state.value("validation_loss", -1.0);
  s.validation_position_error = state.value("validation_position_error", -1.0);
  s.elapsed_seconds = state.value("elapsed_seconds", 0.0);
  return s;
}

}  // namespace silk
