#include "lib/trainer.h"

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
#include <sstream>

#include "dataio/atomic_file.h"
#include "dataio/error.h"
#include "lib/elementwise.h"
#include "lib/loss.h"
#include "lib/model_io.h"
#include "lib/optimizer.h"

namespace silk {

namespace {

std::atomic<bool> g_stop_requested{false};
extern "C" void RequestStop(int) { g_stop_requested = true; }

// Restores the previous SIGINT/SIGTERM handlers when training ends.
class StopSignals {
 public:
  StopSignals() {
    g_stop_requested = false;
    old_int_ = std::signal(SIGINT, RequestStop);
    old_term_ = std::signal(SIGTERM, RequestStop);
  }
  ~StopSignals() {
    std::signal(SIGINT, old_int_);
    std::signal(SIGTERM, old_term_);
  }

 private:
  void (*old_int_)(int);
  void (*old_term_)(int);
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

}  // namespace

std::string ResumePathOf(const std::string& model_path) { return model_path + ".resume"; }
std::string LogPathOf(const std::string& model_path) { return model_path + ".log.csv"; }
std::string CachePathOf(const std::string& model_path) { return model_path + ".cache"; }

TrainResult Train(const TrainOptions& o) {
  namespace fs = std::filesystem;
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
  // One run per output at a time (issue 15, D6): held until Train returns.
  const OutputLock lock(o.out);
  // Temporaries a kill -9 left next to the model and in the cache (D5).
  {
    const fs::path parent = fs::path(o.out).parent_path();
    SweepStaleTemporaries(parent.empty() ? "." : parent.string());
    SweepStaleTemporaries(CachePathOf(o.out));
  }
  const std::string resume_path = ResumePathOf(o.out);
  if (o.resume && !fs::exists(resume_path))
    throw Error("--resume: no checkpoint " + resume_path + " to resume from");
  auto say = [&](const std::string& line) {
    if (!o.quiet) std::cerr << "silk train: " << line << "\n";
  };

  // ---- Data ----
  const auto data_start = Clock::now();
  const std::vector<std::string> files = SelectBvhFiles(o.data, o.subjects);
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
  ModelConfig config = o.sizes;
  config.d_in = InputFeatureCount(joints, o.data_options);
  config.d_out = OutputFeatureCount(joints, o.data_options);
  config.keypos = o.data_options.keyframe_position;
  config.Validate();

  cl::Runtime rt(o.device);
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
  nlohmann::json validation_names = nlohmann::json::array();
  for (int t : split.validation) validation_names.push_back(corpus.takes[t].name);
  training_options["validation_takes"] = validation_names;
  const nlohmann::json skeleton_json = SkeletonJson(corpus.skeleton);
  const nlohmann::json layout_json = FeatureLayoutJson(corpus.skeleton, corpus.rig, o.data_options);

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
    optimiser.LoadState(resume.tensors.at("adam.m").data, resume.tensors.at("adam.v").data,
                        resume.step);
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
    norm = ComputeNormalisation(corpus, train_windows, o.data_options);
    // The model and resume files hold float32 statistics: train with exactly those, so that a
    // resumed run (and inference) normalises with the same numbers as this one.
    for (std::vector<double>* v :
         {&norm.input_mean, &norm.input_std, &norm.output_mean, &norm.output_std})
      for (double& x : *v) x = static_cast<float>(x);
  }
  say(std::to_string(files.size()) + " files (" + std::to_string(load_stats.from_cache) +
      " from cache) in " + Duration(SecondsSince(data_start)) + "; " +
      std::to_string(split.train.size()) + " training takes, " +
      std::to_string(train_windows.size()) + " windows; " +
      std::to_string(validation_windows.size()) + " validation windows; " + config.preset +
      " model, " + std::to_string(model.parameter_count()) + " parameters on " +
      rt.device().device_name);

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
  {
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
  }
  std::ofstream log(log_path, std::ios::app);

  // ---- Memory plan: the largest batch once, then the arena must not grow ----
  const int max_frames = WindowFeatureFramesFor(o.data_options.max_missing);
  Tensor inputs_buffer = MakeTensor(rt, {int64_t{o.batch} * max_frames, config.d_in});
  Tensor targets_buffer = MakeTensor(rt, {int64_t{o.batch} * max_frames, config.d_out});
  Tensor loss = MakeTensor(rt, {1});
  Tensor loss_sum = MakeTensor(rt, {1});
  Zero(rt, loss_sum);
  Arena arena(rt);
  auto run_step = [&](int frames, bool backward) {
    const int64_t rows = int64_t{o.batch} * frames;
    Tensor x = TensorOver(inputs_buffer.buffer, 0, {rows, config.d_in});
    Tensor target = TensorOver(targets_buffer.buffer, 0, {rows, config.d_out});
    arena.Reset();
    Tensor y = model.Forward(arena, x, o.batch, frames);
    const float n = float(rows * config.d_out);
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
  run_step(max_frames, true);
  arena.set_growth_allowed(false);
  rt.Finish();

  // ---- Validation: fixed batches at three gap lengths ----
  std::vector<Batch> validation_batches;
  for (int missing : {5, 15, 30}) {
    for (size_t begin = 0; begin + o.batch <= validation_windows.size(); begin += o.batch) {
      std::vector<WindowRef> part(validation_windows.begin() + begin,
                                  validation_windows.begin() + begin + o.batch);
      validation_batches.push_back(MakeBatch(corpus, part, missing, norm, o.data_options));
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
      Tensor y = run_step(b.frames, false);
      l1 += Download(rt, loss)[0];
      pos += MissingFramePositionError(Download(rt, y), b, norm, joints);
    }
    const double n = static_cast<double>(validation_batches.size());
    *position_error = pos / n;
    return l1 / n;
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
    const Batch batch = MakeBatch(corpus, sampler.Next(o.batch), missing, norm, o.data_options);
    Upload(rt, TensorOver(inputs_buffer.buffer, 0, {int64_t{o.batch} * batch.frames, config.d_in}),
           batch.inputs);
    Upload(rt,
           TensorOver(targets_buffer.buffer, 0, {int64_t{o.batch} * batch.frames, config.d_out}),
           batch.outputs);
    run_step(batch.frames, true);
    Accumulate(rt, loss_sum, loss);
    const double lr = NoamLearningRate(o.lr_factor, config.d_model, step, o.warmup);
    optimiser.Step(static_cast<float>(lr));
    ++interval_steps;

    // Read the flag once: a signal that comes later (e.g. during the validation below) is
    // handled after the next step, which then validates, logs and checkpoints.
    const bool stop = g_stop_requested;
    const bool last = step == o.steps || stop;
    if (step % o.validate_every == 0 || last) {
      if (!validation_batches.empty()) validation_loss = validate(&validation_position);
    }
    if (step % o.log_every == 0 || last) {
      const double mean_loss = Download(rt, loss_sum)[0] / interval_steps;
      Zero(rt, loss_sum);
      const double seconds = SecondsSince(interval_start);
      const double samples_per_second = interval_steps * o.batch / seconds;
      const double eta = (o.steps - step) * seconds / interval_steps;
      const float grad_norm = optimiser.LastGradientNorm();
      char row[256];
      std::snprintf(row, sizeof row, "%lld,%.6f,%.6f,%.4f,%.6e,%.4f,%.1f,%.1f",
                    static_cast<long long>(step), mean_loss, validation_loss, validation_position,
                    lr, grad_norm, samples_per_second, elapsed_before + SecondsSince(start));
      log << row << "\n" << std::flush;
      if (!o.quiet) {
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
    if (step % o.checkpoint_every == 0 || last) write_checkpoint();
    if (stop) {
      result.interrupted = true;
      say("interrupted: checkpoint written at step " + std::to_string(step) + " (" + o.out +
          "); continue with --resume");
      break;
    }
  }
  if (step == first_step) write_checkpoint();  // nothing left to do; still leave a model
  result.step = step;
  result.last_validation = validation_loss;
  say("done: " + std::to_string(step - first_step) + " steps in " + Duration(SecondsSince(start)) +
      "; model " + o.out + ", peak device memory " +
      std::to_string((arena.reserved_bytes() + model.parameter_count() * 8 * 2) >> 20) + " MiB");
  return result;
}

}  // namespace silk
