#include "lib/train/trainer.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <sstream>
#include <string_view>

#include "lib/compute/elementwise.h"
#include "lib/compute/loss.h"
#include "lib/compute/optimizer.h"
#include "lib/model/model_io.h"
#include "lib/train/distributed.h"
#include "lib/util/atomic_file.h"
#include "lib/util/error.h"

namespace silk {

namespace {

std::atomic<bool> g_stop_requested{false};
extern "C" void RequestStop(int) { g_stop_requested = true; }

// Restores the previous SIGINT/SIGTERM/SIGUSR1 handlers when training ends. SIGUSR1 is there
// for launchers that forward it (Open MPI's mpirun turns SIGINT/SIGTERM into a SIGTERM to the
// ranks followed by a SIGKILL after odls_base_sigkill_timeout, 1 s by default).
class StopSignals {
 public:
  StopSignals() {
    g_stop_requested = false;
    old_int_ = std::signal(SIGINT, RequestStop);
    old_term_ = std::signal(SIGTERM, RequestStop);
    old_usr1_ = std::signal(SIGUSR1, RequestStop);
  }
  ~StopSignals() {
    std::signal(SIGINT, old_int_);
    std::signal(SIGTERM, old_term_);
    std::signal(SIGUSR1, old_usr1_);
  }

 private:
  void (*old_int_)(int);
  void (*old_term_)(int);
  void (*old_usr1_)(int);
};

using Clock = std::chrono::steady_clock;
double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

std::string Duration(double seconds) {
  char text[32];
  const long s = static_cast<long>(seconds + 0.5);
  if (s >= 3600)
    std::snprintf(text, sizeof text, "%ldh%02ldm", s / 3600, (s / 60) % 60);
  else
    std::snprintf(text, sizeof text, "%ldm%02lds", s / 60, s % 60);
  return text;
}

nlohmann::json ConfigJson(const ModelConfig& c) {
  return {{"preset", c.preset}, {"d_model", c.d_model}, {"layers", c.layers}, {"heads", c.heads},
          {"d_ff", c.d_ff},     {"d_in", c.d_in},       {"d_out", c.d_out}};
}

HostTensor FlatTensor(std::vector<float> values) {
  const int64_t n = static_cast<int64_t>(values.size());
  return HostTensor({n}, std::move(values));
}

// Mean Euclidean error (file units, cm for LaFAN1) of the world joint positions of the missing
// frames, from normalised predicted and true poses.
double MissingFramePositionError(const std::vector<float>& predicted, const Batch& batch,
                                 const Normalisation& norm, int joints) {
  const int d = batch.d_out;
  double sum = 0;
  int64_t count = 0;
  auto world = [&](const float* normalised, int j, double* out) {
    double pose[4 + 3];
    for (int k = 0; k < 4; ++k) pose[k] = normalised[k] * norm.output_std[k] + norm.output_mean[k];
    for (int k = 0; k < 3; ++k) {
      const int i = 4 + 3 * j + k;
      pose[4 + k] = normalised[i] * norm.output_std[i] + norm.output_mean[i];
    }
    const double angle = std::atan2(pose[3], pose[2]);
    const double c = std::cos(angle), s = std::sin(angle);
    // R_y(θ) p + (x, 0, z), with R_y(θ) (1,0,0) = (cos θ, 0, -sin θ).
    out[0] = c * pose[4] + s * pose[6] + pose[0];
    out[1] = pose[5];
    out[2] = -s * pose[4] + c * pose[6] + pose[1];
  };
  for (int b = 0; b < batch.batch; ++b) {
    for (int t = kContextFrames; t < kContextFrames + batch.missing; ++t) {
      const size_t row = (size_t(b) * batch.frames + t) * d;
      for (int j = 0; j < joints; ++j) {
        double p[3], q[3];
        world(predicted.data() + row, j, p);
        world(batch.outputs.data() + row, j, q);
        sum += std::sqrt((p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]) +
                         (p[2] - q[2]) * (p[2] - q[2]));
        ++count;
      }
    }
  }
  return count ? sum / count : 0.0;
}

// Rank 0's normalisation statistics on every rank (computed once, from the same windows).
void BroadcastNormalisation(const ProcessGroup& group, Normalisation* norm) {
  std::vector<double>* parts[] = {&norm->input_mean, &norm->input_std, &norm->output_mean,
                                  &norm->output_std};
  double sizes[4];
  for (int i = 0; i < 4; ++i) sizes[i] = static_cast<double>(parts[i]->size());
  group.Broadcast(sizes, 4);
  for (int i = 0; i < 4; ++i) {
    parts[i]->resize(static_cast<size_t>(sizes[i]));
    group.Broadcast(parts[i]->data(), parts[i]->size());
  }
}

TrainResult TrainRank(const TrainOptions& o, const ProcessGroup& group, bool* set_up);

}  // namespace

std::string ResumePathOf(const std::string& model_path) { return model_path + ".resume"; }
std::string LogPathOf(const std::string& model_path) { return model_path + ".log.csv"; }
std::string CachePathOf(const std::string& model_path) { return model_path + ".cache"; }

TrainResult Train(const TrainOptions& o) {
  const ProcessGroup& group = ProcessGroup::World();
  bool set_up = false;
  try {
    return TrainRank(o, group, &set_up);
  } catch (const OtherRankFailed&) {
    throw;
  } catch (const std::exception& e) {
    if (!group.distributed()) throw;
    // Set-up errors (bad input: every rank sees the same) end the job with one line from the
    // lowest failing rank; later ones, e.g. a device failing on one rank, end it at once.
    if (!set_up) group.Agree(e.what());
    group.AbortJob(e.what());
    throw;
  }
}

namespace {

TrainResult TrainRank(const TrainOptions& o, const ProcessGroup& group, bool* set_up) {
  namespace fs = std::filesystem;
  const bool lead = group.rank() == 0;  // prints, logs, validates and checkpoints
  CheckDataOptions(o.data_options);
  if (o.batch < 1) throw Error("--batch must be at least 1");
  if (o.steps < 1) throw Error("--steps must be at least 1");
  for (auto [name, value] : {std::pair<const char*, int64_t>{"--warmup", o.warmup},
                             {"--checkpoint-every", o.checkpoint_every},
                             {"--log-every", o.log_every},
                             {"--validate-every", o.validate_every}})
    if (value < 1)
      throw Error(std::string(name) + " must be at least 1, not " + std::to_string(value));
  if (o.validation_windows < 0) throw Error("--validation-windows must not be negative");
  for (auto [name, value] : {std::pair<const char*, double>{"--extra-keys", o.extra_keys},
                             {"--known-root", o.known_root}})
    if (!(value >= 0.0 && value <= 1.0))
      throw Error(std::string(name) + " is a probability: 0..1, not " + std::to_string(value));
  const bool control = o.extra_keys > 0 || o.known_root > 0;
  if (control && o.data_options.fill != MissingFill::kZeros)
    throw Error("--extra-keys / --known-root need --fill zeros");
  if (!o.init_from.empty() && o.resume)
    throw Error(
        "--init-from starts a new run: it cannot go with --resume (the checkpoint has "
        "the weights)");
  // Read before anything is written, so that a bad file is one error line and no output.
  std::optional<ModelFile> init;
  if (!o.init_from.empty()) init = LoadModelFile(o.init_from);
  // One run per output at a time (issue 15, D6): held until Train returns, by rank 0, the one
  // process of a job that writes the output (the other ranks would find it taken).
  std::optional<OutputLock> lock;
  if (lead) lock.emplace(o.out);
  // Temporaries a kill -9 left next to the model and in the cache (D5).
  if (lead) {
    const fs::path parent = fs::path(o.out).parent_path();
    SweepStaleTemporaries(parent.empty() ? "." : parent.string());
    SweepStaleTemporaries(CachePathOf(o.out));
  }
  const std::string resume_path = ResumePathOf(o.out);
  if (o.resume && !fs::exists(resume_path))
    throw Error("--resume: no checkpoint " + resume_path + " to resume from");
  auto say = [&](const std::string& line) {
    if (!o.quiet && lead) std::cerr << "silk train: " << line << "\n";
  };

  // ---- Data ----
  const auto data_start = Clock::now();
  const std::vector<std::string> files = SelectBvhFiles(o.data, o.subjects);
  if (group.distributed()) {
    // Each rank first fills the feature cache for its share of the files (entries are written
    // atomically), so that every file is parsed once, in parallel; then all load from the cache.
    std::vector<std::string> share;
    for (size_t i = group.rank(); i < files.size(); i += group.size()) share.push_back(files[i]);
    if (!share.empty()) LoadTrainingCorpus(share, CachePathOf(o.out), o.data_options);
    group.Agree("");
  }
  CorpusLoadStats load_stats;
  const TrainingCorpus corpus =
      LoadTrainingCorpus(files, CachePathOf(o.out), o.data_options, &load_stats);
  const TakeSplit split = SplitTakes(corpus, o.validation_takes);
  const int window_length = WindowLengthFor(o.data_options.max_missing);
  const std::vector<WindowRef> train_windows =
      MakeWindows(corpus, split.train, o.data_options.window_offset, window_length);
  if (train_windows.empty())
    throw Error("no training windows: every training take is shorter than " +
                std::to_string(window_length) + " frames");
  std::vector<WindowRef> validation_windows;
  {
    const std::vector<WindowRef> all =
        MakeWindows(corpus, split.validation, o.data_options.window_offset, window_length);
    const size_t keep = std::min(all.size(), static_cast<size_t>(o.validation_windows));
    for (size_t i = 0; i < keep; ++i) validation_windows.push_back(all[i * all.size() / keep]);
  }
  const int joints = corpus.skeleton.joint_count();
  DataOptions data_options = o.data_options;
  if (control) data_options.known_mask = true;
  ModelConfig config = o.sizes;
  if (init) {
    // The sizes are the file's; its feature switches must be this run's (except the mask,
    // which a fine-tune may add).
    const ModelConfig file_config = ConfigOf(init->meta);
    config.preset = file_config.preset;
    config.d_model = file_config.d_model;
    config.layers = file_config.layers;
    config.heads = file_config.heads;
    config.d_ff = file_config.d_ff;
    DataOptions file_options = DataOptionsOf(init->meta);
    if (file_options.known_mask) data_options.known_mask = true;
    auto strip = [](nlohmann::json layout) {
      for (const char* key : {"known_mask", "known_mask_columns", "d_in"}) layout.erase(key);
      return layout;
    };
    const nlohmann::json mine = strip(FeatureLayoutJson(corpus.skeleton, corpus.rig, data_options));
    const nlohmann::json theirs = strip(init->meta.feature_layout);
    for (auto it = mine.begin(); it != mine.end(); ++it)
      if (!theirs.contains(it.key()) || theirs.at(it.key()) != it.value())
        throw Error("--init-from " + o.init_from + ": the model's feature layout has " + it.key() +
                    " = " + (theirs.contains(it.key()) ? theirs.at(it.key()).dump() : "(none)") +
                    ", this run " + it.value().dump() + " (pass the switches it was trained with)");
    CheckCompatible(init->meta, SkeletonJson(corpus.skeleton), init->meta.feature_layout);
  }
  config.d_in = InputFeatureCount(joints, data_options);
  config.d_out = OutputFeatureCount(joints, data_options);
  config.keypos = data_options.keyframe_position;
  config.Validate();

  cl::Runtime rt(cl::SelectDeviceForRank(o.device, group.local_rank()));
  SilkModel model(rt, config);
  model.Initialize(o.seed);
  AdamW optimiser(rt, model.OptimizerParameters());
  WindowSampler sampler(train_windows, o.seed);
  std::mt19937_64 rng(o.seed * 0x9E3779B97F4A7C15ULL + 1);
  int64_t step = 0;
  Normalisation norm;
  // The last validation (logged in every row until the next) and the training time before
  // this run, carried over by the resume file.
  double validation_loss = -1, validation_position = -1, elapsed_before = 0;
  auto start = Clock::now();  // of this run's training loop

  nlohmann::json training_options = {{"batch", o.batch},
                                     {"steps", o.steps},
                                     {"warmup", o.warmup},
                                     {"lr_factor", o.lr_factor},
                                     {"seed", o.seed},
                                     {"window_offset", o.data_options.window_offset},
                                     {"max_missing", o.data_options.max_missing},
                                     {"subjects", FormatSubjectList(o.subjects)},
                                     {"files", files.size()},
                                     {"train_windows", train_windows.size()},
                                     {"validation_windows", validation_windows.size()}};
  if (control) {
    training_options["extra_keys"] = o.extra_keys;
    training_options["known_root"] = o.known_root;
  }
  if (init) {
    training_options["init_from"] = o.init_from;
    training_options["init_from_step"] = init->meta.training_step;
  }
  nlohmann::json validation_names = nlohmann::json::array();
  for (int t : split.validation) validation_names.push_back(corpus.takes[t].name);
  training_options["validation_takes"] = validation_names;
  const nlohmann::json skeleton_json = SkeletonJson(corpus.skeleton);
  const nlohmann::json layout_json = FeatureLayoutJson(corpus.skeleton, corpus.rig, data_options);

  if (o.resume) {
    ResumeFile resume = LoadResumeFile(resume_path);
    const nlohmann::json& s = resume.state;
    if (s.at("config") != ConfigJson(config))
      throw Error(resume_path + " is for a model of other sizes: " + s.at("config").dump() +
                  " (this run: " + ConfigJson(config).dump() + ")");
    if (s.at("feature_layout") != layout_json)
      throw Error(resume_path + " was trained with another feature layout or skeleton");
    std::map<std::string, HostTensor> weights;
    for (auto& [name, t] : resume.tensors)
      if (name.rfind("weights.", 0) == 0) weights[name.substr(8)] = t;
    model.ImportWeights(weights);
    // A fine-tune (--init-from) counts AdamW's steps from 0 while `step` goes on from the file.
    optimiser.LoadState(resume.tensors.at("adam.m").data, resume.tensors.at("adam.v").data,
                        s.value("adam_step", resume.step));
    // A checkpoint from before --max-missing existed was trained with the design's 30.
    const int resumed_max_missing = s.value("max_missing", kMaxMissing);
    if (resumed_max_missing == o.data_options.max_missing) {
      sampler.Seek({s.at("sampler_epoch").get<uint64_t>(), s.at("sampler_index").get<uint64_t>()});
    } else {
      // Other windows, so the saved position means nothing: start the next epoch of these.
      sampler.Seek({s.at("sampler_epoch").get<uint64_t>() + 1, 0});
      say("the checkpoint was trained with --max-missing " + std::to_string(resumed_max_missing) +
          "; going on with " + std::to_string(o.data_options.max_missing) + " (" +
          std::to_string(window_length) + "-frame windows, a new epoch)");
    }
    std::istringstream(s.at("rng").get<std::string>()) >> rng;
    auto vec = [&](const char* name) {
      const auto& d = resume.tensors.at(name).data;
      return std::vector<double>(d.begin(), d.end());
    };
    norm.input_mean = vec(kNormInputMean);
    norm.input_std = vec(kNormInputStd);
    norm.output_mean = vec(kNormOutputMean);
    norm.output_std = vec(kNormOutputStd);
    step = resume.step;
    validation_loss = s.value("validation_loss", -1.0);
    validation_position = s.value("validation_position_error", -1.0);
    elapsed_before = s.value("elapsed_seconds", 0.0);
    say("resuming " + resume_path + " at step " + std::to_string(step));
  } else {
    if (fs::exists(resume_path))
      throw Error(resume_path +
                  " exists: pass --resume to continue that run, or remove it to "
                  "start over");
    if (init) {
      // The file's weights; the input columns it lacks get zero weights.
      std::map<std::string, HostTensor> weights;
      for (const auto& [name, t] : init->tensors)
        if (name.rfind("norm.", 0) != 0) weights[name] = t;
      HostTensor& inp = weights.at("inp.weight");
      const int64_t old_in = inp.shape.at(1);
      if (old_in > config.d_in)
        throw Error("--init-from " + o.init_from + ": its input has " + std::to_string(old_in) +
                    " columns, more than this run's " + std::to_string(config.d_in));
      if (old_in < config.d_in) {
        std::vector<float> padded(static_cast<size_t>(config.d_model) * config.d_in, 0.0f);
        for (int r = 0; r < config.d_model; ++r)
          std::copy(inp.data.begin() + r * old_in, inp.data.begin() + (r + 1) * old_in,
                    padded.begin() + static_cast<size_t>(r) * config.d_in);
        inp = HostTensor({config.d_model, config.d_in}, std::move(padded));
      }
      model.ImportWeights(weights);
      // The run's AdamW moments when MODEL.resume lies next to it at the same step: the
      // fine-tune then continues that optimiser (the new columns' moments start at zero) instead
      // of a fresh one, whose first bias-corrected steps move every weight by about lr.
      const std::string init_resume = ResumePathOf(o.init_from);
      if (fs::exists(init_resume)) {
        const ResumeFile r = LoadResumeFile(init_resume);
        if (r.step != init->meta.training_step) {
          say(init_resume + " is at step " + std::to_string(r.step) + ", the model at " +
              std::to_string(init->meta.training_step) + ": AdamW starts afresh");
        } else {
          const std::vector<float>& old_m = r.tensors.at("adam.m").data;
          const std::vector<float>& old_v = r.tensors.at("adam.v").data;
          std::vector<float> m(static_cast<size_t>(optimiser.parameter_count()), 0.0f);
          std::vector<float> v(m.size(), 0.0f);
          size_t from = 0, to = 0;
          for (const SilkModel::Parameter& p : model.parameters()) {
            const size_t n = static_cast<size_t>(p.value.numel());
            const bool input = p.name == "inp.weight";
            const size_t old_n = input ? static_cast<size_t>(config.d_model) * old_in : n;
            if (from + old_n > old_m.size() || old_v.size() != old_m.size())
              throw Error(init_resume + ": its AdamW moments do not fit " + o.init_from);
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
            throw Error(init_resume + ": its AdamW moments do not fit " + o.init_from);
          optimiser.LoadState(m, v, r.state.value("adam_step", r.step));
          say("AdamW moments and step from " + init_resume);
        }
      }
      norm = NormalisationOf(*init);
      ExtendNormalisationForMask(joints, data_options, &norm);
      if (static_cast<int>(norm.input_mean.size()) != config.d_in)
        throw Error("--init-from " + o.init_from + ": its input statistics have " +
                    std::to_string(norm.input_mean.size()) + " values, this run needs " +
                    std::to_string(config.d_in));
      step = init->meta.training_step;
      say("starting from " + o.init_from + " (step " + std::to_string(step) + ", " +
          std::to_string(config.d_in - old_in) + " new input columns at zero)");
    } else if (lead) {  // the others get these statistics from rank 0 below
      norm = ComputeNormalisation(corpus, train_windows, data_options);
      // The model and resume files hold float32 statistics: train with exactly those, so that a
      // resumed run (and inference) normalises with the same numbers as this one.
      for (std::vector<double>* v :
           {&norm.input_mean, &norm.input_std, &norm.output_mean, &norm.output_std})
        for (double& x : *v) x = static_cast<float>(x);
    }
  }
  group.Agree("");  // every rank is set up: the errors of bad input are behind
  *set_up = true;
  if (!o.resume && !init) BroadcastNormalisation(group, &norm);
  const int global_batch = o.batch * group.size();  // windows per optimiser step, all ranks
  training_options["batch"] = global_batch;
  if (group.distributed()) training_options["ranks"] = group.size();
  say(std::to_string(files.size()) + " files (" + std::to_string(load_stats.from_cache) +
      " from cache) in " + Duration(SecondsSince(data_start)) + "; " +
      std::to_string(split.train.size()) + " training takes, " +
      std::to_string(train_windows.size()) + " windows; " +
      std::to_string(validation_windows.size()) + " validation windows; " + config.preset +
      " model, " + std::to_string(model.parameter_count()) + " parameters on " +
      rt.device().device_name +
      (group.distributed()
           ? "; " + std::to_string(group.size()) + " ranks of batch " + std::to_string(o.batch) +
                 " (" + std::to_string(global_batch) + " windows a step)"
           : std::string()));

  // ---- Checkpoints ----
  auto write_checkpoint = [&]() {
    ResumeFile resume;
    resume.step = step;
    std::ostringstream rng_text;
    rng_text << rng;
    const WindowSampler::Position position = sampler.position();
    resume.state = {{"config", ConfigJson(config)},
                    {"feature_layout", layout_json},
                    {"rng", rng_text.str()},
                    {"sampler_epoch", position.epoch},
                    {"sampler_index", position.index},
                    {"max_missing", o.data_options.max_missing},
                    {"seed", o.seed},
                    {"adam_step", optimiser.step()},
                    {"validation_loss", validation_loss},
                    {"validation_position_error", validation_position},
                    {"elapsed_seconds", elapsed_before + SecondsSince(start)}};
    for (auto& [name, t] : model.ExportWeights()) resume.tensors["weights." + name] = t;
    std::vector<float> m, v;
    optimiser.SaveState(&m, &v);
    resume.tensors["adam.m"] = FlatTensor(std::move(m));
    resume.tensors["adam.v"] = FlatTensor(std::move(v));
    ModelFile file = MakeModelFile(model, norm, skeleton_json, layout_json, step, training_options);
    for (const char* name : {kNormInputMean, kNormInputStd, kNormOutputMean, kNormOutputStd})
      resume.tensors[name] = file.tensors[name];
    // Resume first: if we die between the two, the resume file is the newer and complete one.
    SaveResumeFile(resume_path, resume);
    SaveModelFile(o.out, file);
  };

  // ---- Log ----
  const std::string log_path = LogPathOf(o.out);
  std::ofstream log;
  if (lead) {
    // Keep the rows of steps already made (a resumed run rewrites what came after). A row cut
    // short by a kill, a blank or foreign line is dropped, not parsed.
    const std::string header =
        "step,loss,validation_loss,validation_position_error,lr,grad_norm,samples_per_second,"
        "elapsed_seconds";
    const auto commas = std::count(header.begin(), header.end(), ',');
    std::string text = header + "\n";
    std::ifstream old(log_path);
    std::string line;
    if (o.resume && std::getline(old, line)) {
      while (std::getline(old, line)) {
        if (std::count(line.begin(), line.end(), ',') != commas) continue;
        char* end = nullptr;
        const long long row_step = std::strtoll(line.c_str(), &end, 10);
        if (end == line.c_str() || *end != ',' || row_step < 1 || row_step > step) continue;
        text += line + "\n";
      }
    }
    WriteFileAtomically(log_path, text);
    log.open(log_path, std::ios::app);
  }

  // ---- Memory plan: the largest batch once, then the arena must not grow ----
  const int max_frames = WindowFeatureFramesFor(o.data_options.max_missing);
  Tensor inputs_buffer = MakeTensor(rt, {int64_t{o.batch} * max_frames, config.d_in});
  Tensor targets_buffer = MakeTensor(rt, {int64_t{o.batch} * max_frames, config.d_out});
  Tensor loss = MakeTensor(rt, {1});
  Tensor loss_sum = MakeTensor(rt, {1});
  Zero(rt, loss_sum);
  Arena arena(rt);
  // The loss is the mean over the rows of `loss_batch` windows: the global batch in training,
  // so that the ranks' gradients (of their own windows) sum to the gradient of the whole batch.
  auto run_step = [&](int frames, bool backward, int loss_batch) {
    const int64_t rows = int64_t{o.batch} * frames;
    Tensor x = TensorOver(inputs_buffer.buffer, 0, {rows, config.d_in});
    Tensor target = TensorOver(targets_buffer.buffer, 0, {rows, config.d_out});
    arena.Reset();
    Tensor y = model.Forward(arena, x, o.batch, frames);
    const float n = float(int64_t{loss_batch} * frames * config.d_out);
    L1LossForward(rt, y, target, nullptr, n, loss);
    if (backward) {
      Tensor dy = arena.Alloc({rows, config.d_out});
      L1LossBackward(rt, y, target, nullptr, n, dy);
      model.Backward(arena, dy);
    }
    return y;
  };
  Zero(rt, inputs_buffer);
  Zero(rt, targets_buffer);
  run_step(max_frames, true, o.batch);
  arena.set_growth_allowed(false);
  rt.Finish();

  // ---- Validation: fixed batches at three gap lengths ----
  std::vector<Batch> validation_batches;
  for (int missing : {5, 15, 30}) {
    if (!lead) break;
    for (size_t begin = 0; begin + o.batch <= validation_windows.size(); begin += o.batch) {
      std::vector<WindowRef> part(validation_windows.begin() + begin,
                                  validation_windows.begin() + begin + o.batch);
      validation_batches.push_back(MakeBatch(corpus, part, missing, norm, data_options));
    }
  }
  if (!validation_windows.empty() && validation_batches.empty())
    say("note: fewer validation windows than one batch; validation is skipped");
  auto validate = [&](double* position_error) {
    double l1 = 0, pos = 0;
    for (const Batch& b : validation_batches) {
      Tensor x = TensorOver(inputs_buffer.buffer, 0, {int64_t{b.batch} * b.frames, config.d_in});
      Tensor t = TensorOver(targets_buffer.buffer, 0, {int64_t{b.batch} * b.frames, config.d_out});
      Upload(rt, x, b.inputs);
      Upload(rt, t, b.outputs);
      Tensor y = run_step(b.frames, false, b.batch);
      l1 += Download(rt, loss)[0];
      pos += MissingFramePositionError(Download(rt, y), b, norm, joints);
    }
    const double n = static_cast<double>(validation_batches.size());
    *position_error = pos / n;
    return l1 / n;
  };

  // ---- Several ranks: gradients summed on the host, weights checked at checkpoints ----
  std::vector<float> exchange;  // every gradient, then the stop flag
  if (group.distributed()) exchange.resize(model.parameter_count() + 1);
  double allreduce_seconds = 0, wait_seconds = 0, copy_seconds = 0;
  // Sums this step's gradients over the ranks (and the ranks' stop flags: one stopping rank
  // stops all at the same step); returns whether some rank was asked to stop.
  auto sum_gradients = [&](bool stop) {
    const Tensor grads = model.flat_gradients();
    const size_t bytes = static_cast<size_t>(grads.numel()) * sizeof(float);
    rt.Finish();  // this rank's backward
    const auto copied_out = Clock::now();
    rt.queue().Read(grads.buffer, 0, bytes, exchange.data());
    exchange.back() = stop ? 1.0f : 0.0f;
    const auto waiting = Clock::now();
    group.Barrier();  // for the figures only: the wait for the slower rank, not the exchange
    const auto summing = Clock::now();
    group.Sum(exchange.data(), exchange.size());
    const auto summed = Clock::now();
    rt.queue().Write(grads.buffer, 0, bytes, exchange.data());
    allreduce_seconds += std::chrono::duration<double>(summed - summing).count();
    wait_seconds += std::chrono::duration<double>(summing - waiting).count();
    copy_seconds +=
        std::chrono::duration<double>(waiting - copied_out).count() + SecondsSince(summed);
    return exchange.back() > 0;
  };
  // Every rank adds the same sums in the same order, so the weights stay identical; each
  // checkpoint confirms it (and should they ever differ, carries on with rank 0's).
  auto confirm_identical_weights = [&]() {
    if (!group.distributed()) return;
    std::vector<float> values = Download(rt, model.flat_values());
    const uint64_t hash = std::hash<std::string_view>{}(std::string_view(
        reinterpret_cast<const char*>(values.data()), values.size() * sizeof(float)));
    uint64_t lowest, highest;
    group.MinMax(hash, &lowest, &highest);
    if (lowest == highest) return;
    say("warning: the ranks' weights differ at step " + std::to_string(step) +
        "; going on with rank 0's");
    group.Broadcast(values.data(), values.size());
    Upload(rt, model.flat_values(), values);
    std::vector<float> m, v;
    optimiser.SaveState(&m, &v);
    group.Broadcast(m.data(), m.size());
    group.Broadcast(v.data(), v.size());
    optimiser.LoadState(m, v, optimiser.step());
  };

  // ---- Loop ----
  StopSignals signals;
  TrainResult result;
  const int64_t first_step = step;
  start = Clock::now();
  auto interval_start = start;
  int64_t interval_steps = 0;
  while (step < o.steps) {
    ++step;
    const int missing = DrawMissingLength(rng, o.data_options.max_missing);
    // Every rank draws the whole global batch (the same windows whatever the number of ranks)
    // and trains on its slice of it.
    const std::vector<WindowRef> windows = sampler.Next(global_batch);
    const auto first = windows.begin() + int64_t{group.rank()} * o.batch;
    std::vector<WindowControl> controls;
    if (control) {
      const std::vector<WindowControl> all =
          DrawWindowControls(o.seed, step, global_batch, missing, o.extra_keys, o.known_root);
      controls.assign(all.begin() + int64_t{group.rank()} * o.batch,
                      all.begin() + int64_t{group.rank()} * o.batch + o.batch);
    }
    const Batch batch = MakeBatch(corpus, std::vector<WindowRef>(first, first + o.batch), missing,
                                  norm, data_options, control ? &controls : nullptr);
    Upload(rt, TensorOver(inputs_buffer.buffer, 0, {int64_t{o.batch} * batch.frames, config.d_in}),
           batch.inputs);
    Upload(rt,
           TensorOver(targets_buffer.buffer, 0, {int64_t{o.batch} * batch.frames, config.d_out}),
           batch.outputs);
    run_step(batch.frames, true, global_batch);
    Accumulate(rt, loss_sum, loss);
    // Read the flag once: a signal that comes later (e.g. during the validation below) is
    // handled after the next step, which then validates, logs and checkpoints.
    bool stop = g_stop_requested;
    if (group.distributed()) stop = sum_gradients(stop);
    const double lr = NoamLearningRate(o.lr_factor, config.d_model, step, o.warmup);
    optimiser.Step(static_cast<float>(lr));
    ++interval_steps;

    const bool last = step == o.steps || stop;
    if (step % o.validate_every == 0 || last) {
      if (!validation_batches.empty()) validation_loss = validate(&validation_position);
    }
    if (step % o.log_every == 0 || last) {
      double loss_total = Download(rt, loss_sum)[0];  // this rank's share of the mean loss
      group.Sum(&loss_total, 1);
      const double mean_loss = loss_total / interval_steps;
      Zero(rt, loss_sum);
      const double seconds = SecondsSince(interval_start);
      const double samples_per_second = interval_steps * global_batch / seconds;
      const double eta = (o.steps - step) * seconds / interval_steps;
      const float grad_norm = optimiser.LastGradientNorm();
      char row[256];
      std::snprintf(row, sizeof row, "%lld,%.6f,%.6f,%.4f,%.6e,%.4f,%.1f,%.1f",
                    static_cast<long long>(step), mean_loss, validation_loss, validation_position,
                    lr, grad_norm, samples_per_second, elapsed_before + SecondsSince(start));
      if (lead) log << row << "\n" << std::flush;
      if (!o.quiet && lead) {
        char validation_text[64] = "-";  // no validation yet
        if (validation_loss >= 0)
          std::snprintf(validation_text, sizeof validation_text, "%.4f (%.2f cm)", validation_loss,
                        validation_position);
        char line[256];
        std::snprintf(line, sizeof line,
                      "step %lld/%lld  loss %.4f  val %s  lr %.2e  %.0f samples/s  ETA %s",
                      static_cast<long long>(step), static_cast<long long>(o.steps), mean_loss,
                      validation_text, lr, samples_per_second, Duration(eta).c_str());
        std::cerr << "silk train: " << line << "\n";
      }
      result.last_loss = mean_loss;
      interval_start = Clock::now();
      interval_steps = 0;
    }
    if (step % o.checkpoint_every == 0 || last) {
      confirm_identical_weights();
      if (lead) write_checkpoint();
    }
    if (stop) {
      result.interrupted = true;
      say("interrupted: checkpoint written at step " + std::to_string(step) + " (" + o.out +
          "); continue with --resume");
      break;
    }
  }
  if (step == first_step && lead) write_checkpoint();  // nothing left to do; still leave a model
  result.step = step;
  result.last_validation = validation_loss;
  say("done: " + std::to_string(step - first_step) + " steps in " + Duration(SecondsSince(start)) +
      "; model " + o.out + ", peak device memory " +
      std::to_string((arena.reserved_bytes() + model.parameter_count() * 8 * 2) >> 20) + " MiB");
  if (group.distributed() && step > first_step) {
    const double per_step = 1000.0 / double(step - first_step);
    char text[200];
    std::snprintf(text, sizeof text,
                  "%d ranks: all-reduce %.2f ms/step, waiting for the slower rank %.2f ms/step, "
                  "gradient copies device<->host %.2f ms/step",
                  group.size(), allreduce_seconds * per_step, wait_seconds * per_step,
                  copy_seconds * per_step);
    say(text);
  }
  return result;
}

}  // namespace

}  // namespace silk
