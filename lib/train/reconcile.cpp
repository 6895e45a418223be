#include "lib/train/reconcile.h"

#include <algorithm>
#include <filesystem>

#include "lib/model/model_io.h"
#include "lib/train/checkpoint.h"
#include "lib/util/error.h"
#include "lib/util/sha256.h"
#include "lib/util/text.h"

namespace silk {

// ---- --resume ----

GapDraw GapDrawOfRun(const std::optional<GapDraw>& option, const ResumeState* resumed,
                     const SayLine& say) {
  if (!resumed) return option.value_or(GapDraw::kInverse);
  const GapDraw draw = option.value_or(resumed->gap_draw);
  if (draw != resumed->gap_draw)
    say(std::string("the checkpoint drew its gap lengths ") + GapDrawName(resumed->gap_draw) +
        "; going on with --gap-draw " + GapDrawName(draw));
  return draw;
}

double DropoutOfRun(const std::optional<double>& option, const ResumeState* resumed,
                    const SayLine& say) {
  const double resumed_dropout = resumed ? resumed->dropout : 0.0;
  const double dropout = option.value_or(resumed_dropout);
  if (resumed && dropout != resumed_dropout)
    say("the checkpoint trained with dropout " + ShortNumber(resumed_dropout) +
        "; going on with --dropout " + ShortNumber(dropout));
  return dropout;
}

std::optional<MirrorMap> MirrorMapOfRun(MirrorMode mode, const ResumeState* resumed,
                                        const Skeleton& skeleton, const FeatureRig& rig,
                                        const SayLine& say) {
  if (mode == MirrorMode::kOff || (mode == MirrorMode::kAuto && resumed && !resumed->mirror))
    return std::nullopt;
  std::string why_not;
  std::optional<MirrorMap> map =
      MirrorMapFor(resumed ? MirrorMode::kOn : mode, skeleton, rig, "--mirror", &why_not);
  if (!map) say("training without mirrored takes (--mirror auto): " + why_not);
  return map;
}

void CheckCheckpointFitsRun(const ResumeState& resumed, const nlohmann::json& config,
                            const nlohmann::json& feature_layout, const std::string& resume_path) {
  if (resumed.config != config)
    throw Error(resume_path + " is for a model of other sizes: " + resumed.config.dump() +
                " (this run: " + config.dump() + ")");
  if (resumed.feature_layout != feature_layout)
    throw Error(resume_path + " was trained with another feature layout or skeleton");
}

WindowSampler::Position ResumedSamplerPosition(const ResumeState& resumed, bool mirror,
                                               int max_missing, int window_length,
                                               const SayLine& say) {
  if (resumed.mirror != mirror) {
    // Twice or half the windows: the saved position means nothing either.
    say(std::string("the checkpoint was trained ") + (resumed.mirror ? "with" : "without") +
        " --mirror; going on " + (mirror ? "with" : "without") + " it (a new epoch)");
    return {resumed.sampler.epoch + 1, 0};
  }
  if (resumed.max_missing == max_missing) return resumed.sampler;
  // Other windows, so the saved position means nothing: start the next epoch of these.
  say("the checkpoint was trained with --max-missing " + std::to_string(resumed.max_missing) +
      "; going on with " + std::to_string(max_missing) + " (" + std::to_string(window_length) +
      "-frame windows, a new epoch)");
  return {resumed.sampler.epoch + 1, 0};
}

void CarryInitFrom(const nlohmann::json& checkpoint_options, nlohmann::json* training_options) {
  for (const char* key : {"init_from", "init_from_sha256", "init_from_step"})
    if (checkpoint_options.contains(key)) (*training_options)[key] = checkpoint_options.at(key);
}

// ---- --init-from ----

void AdoptInitFromSizes(const ModelFile& init, const std::string& init_path,
                        const Skeleton& skeleton, const FeatureRig& rig, ModelConfig* config,
                        DataOptions* data_options) {
  // The sizes are the file's; its feature switches must be this run's (except the mask, which
  // a fine-tune may add).
  const ModelConfig file_config = ConfigOf(init.meta);
  config->preset = file_config.preset;
  config->d_model = file_config.d_model;
  config->layers = file_config.layers;
  config->heads = file_config.heads;
  config->d_ff = file_config.d_ff;
  if (DataOptionsOf(init.meta).known_mask) data_options->known_mask = true;
  auto strip = [](nlohmann::json layout) {
    for (const char* key : {"known_mask", "known_mask_columns", "d_in"}) layout.erase(key);
    return layout;
  };
  const nlohmann::json mine = strip(FeatureLayoutJson(skeleton, rig, *data_options));
  const nlohmann::json theirs = strip(init.meta.feature_layout);
  for (auto it = mine.begin(); it != mine.end(); ++it)
    if (!theirs.contains(it.key()) || theirs.at(it.key()) != it.value())
      throw Error("--init-from " + init_path + ": the model's feature layout has " + it.key() +
                  " = " + (theirs.contains(it.key()) ? theirs.at(it.key()).dump() : "(none)") +
                  ", this run " + it.value().dump() + " (pass the switches it was trained with)");
  CheckCompatible(init.meta, SkeletonJson(skeleton), init.meta.feature_layout);
}

void RecordInitFrom(const ModelFile& init, const std::string& init_path,
                    nlohmann::json* training_options) {
  (*training_options)["init_from"] = std::filesystem::path(init_path).filename().string();
  (*training_options)["init_from_sha256"] = Sha256HexOfFile(init_path);
  (*training_options)["init_from_step"] = init.meta.training_step;
}

int64_t InitFromInputColumns(const ModelFile& init) {
  return init.tensors.at("inp.weight").shape.at(1);
}

std::map<std::string, HostTensor> InitFromWeights(const ModelFile& init,
                                                  const std::string& init_path,
                                                  const ModelConfig& config) {
  std::map<std::string, HostTensor> weights;
  for (const auto& [name, t] : init.tensors)
    if (name.rfind("norm.", 0) != 0) weights[name] = t;
  HostTensor& inp = weights.at("inp.weight");
  const int64_t old_in = inp.shape.at(1);
  if (old_in > config.d_in)
    throw Error("--init-from " + init_path + ": its input has " + std::to_string(old_in) +
                " columns, more than this run's " + std::to_string(config.d_in));
  if (old_in < config.d_in) {
    std::vector<float> padded(static_cast<size_t>(config.d_model) * config.d_in, 0.0f);
    for (int r = 0; r < config.d_model; ++r)
      std::copy(inp.data.begin() + r * old_in, inp.data.begin() + (r + 1) * old_in,
                padded.begin() + static_cast<size_t>(r) * config.d_in);
    inp = HostTensor({config.d_model, config.d_in}, std::move(padded));
  }
  return weights;
}

std::optional<AdamMoments> InitFromMoments(const ModelFile& init, const std::string& init_path,
                                           const SilkModel& model, int64_t moment_count,
                                           const SayLine& say) {
  const std::string init_resume = ResumePathOf(init_path);
  if (!std::filesystem::exists(init_resume)) return std::nullopt;
  const ResumeFile r = LoadResumeFile(init_resume);
  if (r.step != init.meta.training_step) {
    say(init_resume + " is at step " + std::to_string(r.step) + ", the model at " +
        std::to_string(init.meta.training_step) + ": AdamW starts afresh");
    return std::nullopt;
  }
  const ModelConfig& config = model.config();
  const int64_t old_in = InitFromInputColumns(init);
  const std::vector<float>& old_m = r.tensors.at("adam.m").data;
  const std::vector<float>& old_v = r.tensors.at("adam.v").data;
  AdamMoments moments;
  std::vector<float>& m = moments.m;
  std::vector<float>& v = moments.v;
  m.assign(static_cast<size_t>(moment_count), 0.0f);
  v.assign(m.size(), 0.0f);
  size_t from = 0, to = 0;
  for (const SilkModel::Parameter& p : model.parameters()) {
    const size_t n = static_cast<size_t>(p.value.numel());
    const bool input = p.name == "inp.weight";
    const size_t old_n = input ? static_cast<size_t>(config.d_model) * old_in : n;
    if (from + old_n > old_m.size() || old_v.size() != old_m.size())
      throw Error(init_resume + ": its AdamW moments do not fit " + init_path);
    if (input) {
      for (int row = 0; row < config.d_model; ++row)
        for (int64_t c = 0; c < old_in; ++c) {
          m[to + row * config.d_in + c] = old_m[from + row * old_in + c];
          v[to + row * config.d_in + c] = old_v[from + row * old_in + c];
        }
    } else {
      std::copy(old_m.begin() + from, old_m.begin() + from + n, m.begin() + to);
      std::copy(old_v.begin() + from, old_v.begin() + from + n, v.begin() + to);
    }
    from += old_n;
    to += n;
  }
  if (from != old_m.size())
    throw Error(init_resume + ": its AdamW moments do not fit " + init_path);
  moments.step = r.state.value("adam_step", r.step);
  return moments;
}

Normalisation InitFromNormalisation(const ModelFile& init, const std::string& init_path, int joints,
                                    const DataOptions& data_options, int d_in) {
  Normalisation norm = NormalisationOf(init);
  ExtendNormalisationForMask(joints, data_options, &norm);
  if (static_cast<int>(norm.input_mean.size()) != d_in)
    throw Error("--init-from " + init_path + ": its input statistics have " +
                std::to_string(norm.input_mean.size()) + " values, this run needs " +
                std::to_string(d_in));
  return norm;
}

}  // namespace silk
