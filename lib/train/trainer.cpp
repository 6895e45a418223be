#include "lib/train/trainer.h"

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <optional>

#include "lib/compute/dropout.h"
#include "lib/compute/elementwise.h"
#include "lib/compute/optimizer.h"
#include "lib/model/model_io.h"
#include "lib/train/distributed.h"
#include "lib/train/gradient_sum.h"
#include "lib/train/progress_line.h"
#include "lib/train/reconcile.h"
#include "lib/train/resume_state.h"
#include "lib/train/run_checkpoint.h"
#include "lib/train/run_setup.h"
#include "lib/train/shard_pass.h"
#include "lib/train/shards.h"
#include "lib/train/stop_signals.h"
#include "lib/train/training_log.h"
#include "lib/train/validation.h"
#include "lib/util/atomic_file.h"
#include "lib/util/error.h"

namespace silk {

namespace {

using Clock = std::chrono::steady_clock;
double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// One rank's training run, in the order it happens (read top to bottom, like llm.c's loop):
//   SetUp:   the options and the data (run_setup.h), the device, model and optimiser, then the
//            resume file, the --init-from model or fresh normalisation statistics. Bad input
//            fails here, on every rank alike.
//   Prepare: the statistics shared by the ranks, the first progress line, the log, the memory
//            plan (shard_pass.h), the validation batches (validation.h).
//   Loop:    every step trains on the step's shards (TrainStep), then validates, logs and
//            checkpoints (run_checkpoint.h) at their intervals; a stop request (stop_signals.h)
//            ends it with a checkpoint.
// Beside it: the resume file's state (resume_state.h), how the options meet a checkpoint or an
// --init-from model (reconcile.h), the sum of the shards' gradients over the ranks
// (gradient_sum.h), the log (training_log.h) and the progress lines (progress_line.h).
class TrainingRun {
 public:
  TrainingRun(const TrainOptions& o, const ProcessGroup& group)
      : o_(o), group_(group), lead_(group.rank() == 0) {}

  void SetUp();
  void Prepare();
  TrainResult Loop();

 private:
  // ---- Set-up ----
  void CreateModel();
  void Resume();
  void StartFresh();
  void StartFromModelFile();
  // ---- The step ----
  bool TrainStep();
  void RunShard(const std::vector<WindowRef>& windows, int missing, int shard);
  // ---- Validation, log, checkpoints ----
  void Validate();
  void LogRow();
  void Checkpoint();
  void WriteCheckpoint();
  void SayDone();
  void Say(const std::string& line) const {
    if (!o_.quiet && lead_) std::cerr << "silk train: " << line << "\n";
  }
  SayLine Sayer() const {
    return [this](const std::string& line) { Say(line); };
  }

  const TrainOptions& o_;
  const ProcessGroup& group_;
  const bool lead_;  // rank 0: prints, logs, validates and checkpoints
  std::optional<OutputLock> lock_;
  std::string resume_path_;

  // Data (run_setup.h) and what the model files record of the run.
  Clock::time_point data_start_;
  RunData data_;
  ModelRecord record_;
  GapDraw gap_draw_ = GapDraw::kUniform;        // --gap-draw, or the resumed checkpoint's
  double dropout_ = 0;                          // --dropout, or the resumed checkpoint's
  std::optional<silk::Checkpoint> checkpoint_;  // --resume: read in SetUp, used up by Resume
  std::optional<ResumeState> resumed_;          // --resume: the checkpoint's state
  bool control_ = false;                        // --extra-keys or --known-root above 0
  std::optional<ModelFile> init_;               // --init-from
  std::vector<WindowControl> controls_;         // this step's known frames / root path, all windows

  // Shards (lib/train/shards.h): this rank's batch is shards_per_rank_ shards of shard_ windows.
  int global_batch_ = 0;  // windows per optimiser step, all ranks
  int shard_ = 0, shards_per_rank_ = 0, total_shards_ = 0;

  // Device, model, optimiser, data order.
  std::optional<cl::Runtime> rt_;
  std::optional<SilkModel> model_;
  std::optional<AdamW> optimiser_;
  std::optional<WindowSampler> sampler_;
  std::mt19937_64 rng_;
  Normalisation norm_;

  // State carried by the resume file.
  int64_t step_ = 0;
  // The last validation (logged in every row until the next) and the training time before
  // this run.
  double validation_loss_ = -1, validation_position_ = -1, elapsed_before_ = 0;

  // One shard through the model in planned memory; the loss summed over the log interval; the
  // sum of the shards' gradients; the validation batches; the log.
  std::optional<ShardPass> pass_;
  Tensor loss_sum_;
  std::optional<ShardGradientSum> gradient_sum_;
  ValidationSet validation_;
  TrainingLog log_;

  // The loop.
  Clock::time_point start_ = Clock::now(), interval_start_;
  int64_t first_step_ = 0, interval_steps_ = 0;
  double lr_ = 0;
  TrainResult result_;
};

// ---- Set-up ----

void TrainingRun::SetUp() {
  namespace fs = std::filesystem;
  CheckTrainOptions(o_);
  control_ = TrainsAnimatorControl(o_);
  // Read before anything is written, so that a bad file is one error line and no output.
  if (!o_.init_from.empty()) init_ = LoadModelFile(o_.init_from);
  // One run per output at a time, so that two runs never mix one model, resume file and log:
  // held until Train returns, by rank 0, the one process of a job that writes the output (the
  // other ranks would find it taken).
  if (lead_) {
    lock_.emplace(o_.out);
    // Temporaries a kill -9 left next to the model and in the cache.
    const fs::path parent = fs::path(o_.out).parent_path();
    SweepStaleTemporaries(parent.empty() ? "." : parent.string());
    SweepStaleTemporaries(CachePathOf(o_.out));
  }
  resume_path_ = ResumePathOf(o_.out);
  if (o_.resume && !fs::exists(resume_path_))
    throw Error("--resume: no checkpoint " + resume_path_ + " to resume from");
  if (o_.resume) {
    checkpoint_ = LoadCheckpoint(o_.out);
    resumed_ = ParseResumeState(checkpoint_->resume.state, resume_path_);
  }
  const ResumeState* resumed = resumed_ ? &*resumed_ : nullptr;
  const ModelFile* init = init_ ? &*init_ : nullptr;
  data_start_ = Clock::now();
  data_ = LoadRunData(o_, group_, init, resumed, Sayer());
  global_batch_ = o_.batch * group_.size();
  shard_ = ShardWindows(o_.batch, o_.shard);
  shards_per_rank_ = o_.batch / shard_;
  total_shards_ = shards_per_rank_ * group_.size();
  gap_draw_ = GapDrawOfRun(o_.gap_draw, resumed, Sayer());
  dropout_ = DropoutOfRun(o_.dropout, resumed, Sayer());
  record_ = ModelRecordOf(o_, data_, gap_draw_, dropout_, init);
  CreateModel();
  if (o_.resume)
    Resume();
  else
    StartFresh();
  group_.Agree("");  // every rank is set up: the errors of bad input are behind
}

void TrainingRun::CreateModel() {
  rt_.emplace(cl::SelectDeviceForRank(o_.device, group_.local_rank()));
  model_.emplace(*rt_, data_.config);
  model_->Initialize(o_.seed);
  optimiser_.emplace(*rt_, model_->OptimizerParameters());
  sampler_.emplace(data_.train_windows, o_.seed);
  rng_.seed(o_.seed * 0x9E3779B97F4A7C15ULL + 1);
}

void TrainingRun::Resume() {
  const silk::Checkpoint& checkpoint = *checkpoint_;
  const ResumeFile& resume = checkpoint.resume;
  const ResumeState& s = *resumed_;
  CheckCheckpointFitsRun(s, ModelConfigJson(data_.config), record_.feature_layout, resume_path_);
  std::map<std::string, HostTensor> weights;
  for (auto& [name, t] : checkpoint.model.tensors)
    if (name.rfind("norm.", 0) != 0) weights[name] = t;
  model_->ImportWeights(weights);
  // A fine-tune (--init-from) counts AdamW's steps from 0 while `step` goes on from the file.
  optimiser_->LoadState(resume.tensors.at("adam.m").data, resume.tensors.at("adam.v").data,
                        s.adam_step.value_or(resume.step));
  sampler_->Seek(ResumedSamplerPosition(s, data_.mirror, o_.data_options.max_missing,
                                        data_.window_length, Sayer()));
  rng_ = s.rng;
  norm_ = NormalisationOf(checkpoint.model);
  CarryInitFrom(checkpoint.model.meta.training_options, &record_.training_options);
  step_ = resume.step;
  validation_loss_ = s.validation_loss;
  validation_position_ = s.validation_position_error;
  elapsed_before_ = s.elapsed_seconds;
  Say("resuming " + resume_path_ + " at step " + std::to_string(step_));
  checkpoint_.reset();  // its weights and moments are on the device now
}

void TrainingRun::StartFresh() {
  if (std::filesystem::exists(resume_path_))
    throw Error(resume_path_ +
                " exists: pass --resume to continue that run, or remove it to "
                "start over");
  if (init_) {
    StartFromModelFile();  // every rank: the file's weights and statistics
    return;
  }
  if (!lead_) return;  // the others get these statistics from rank 0 (Prepare)
  norm_ = FreshNormalisation(data_);
}

// --init-from: the file's weights, statistics and step, and AdamW's moments when MODEL.resume
// lies next to it at the same step (lib/train/reconcile.h).
void TrainingRun::StartFromModelFile() {
  const ModelConfig& config = data_.config;
  model_->ImportWeights(InitFromWeights(*init_, o_.init_from, config));
  if (const std::optional<AdamMoments> moments =
          InitFromMoments(*init_, o_.init_from, *model_, optimiser_->parameter_count(), Sayer())) {
    optimiser_->LoadState(moments->m, moments->v, moments->step);
    Say("AdamW moments and step from " + ResumePathOf(o_.init_from));
  }
  norm_ =
      InitFromNormalisation(*init_, o_.init_from, data_.joints, data_.data_options, config.d_in);
  step_ = init_->meta.training_step;
  Say("starting from " + o_.init_from + " (step " + std::to_string(step_) + ", " +
      std::to_string(config.d_in - InitFromInputColumns(*init_)) + " new input columns at zero)");
}

// ---- Before the first step ----

void TrainingRun::Prepare() {
  if (!o_.resume && !init_) BroadcastNormalisation(group_, &norm_);
  nlohmann::json& options = record_.training_options;
  options["batch"] = global_batch_;
  options["shard"] = shard_;
  if (group_.distributed()) options["ranks"] = group_.size();
  std::string ranks, shards;
  if (group_.distributed())
    ranks = "; " + std::to_string(group_.size()) + " ranks of batch " + std::to_string(o_.batch) +
            " (" + std::to_string(global_batch_) + " windows a step)";
  if (total_shards_ > 1)
    shards = "; " + std::to_string(total_shards_) + " gradient shards of " +
             std::to_string(shard_) + " windows";
  const size_t train_takes = data_.split.train.size();
  Say(std::to_string(data_.files.size()) + " files (" +
      std::to_string(data_.load_stats.from_cache) + " from cache) in " +
      DurationText(SecondsSince(data_start_)) + "; " +
      (data_.mirror ? std::to_string(train_takes / 2) + " training takes and their mirror images, "
                    : std::to_string(train_takes) + " training takes, ") +
      std::to_string(data_.train_windows.size()) + " windows; " +
      std::to_string(data_.validation_windows.size()) + " validation windows; " +
      data_.config.preset + " model, " + std::to_string(model_->parameter_count()) +
      " parameters on " + rt_->device().device_name + ranks + shards);
  // Rank 0 keeps the rows of the steps already made (a resumed run makes the later ones again).
  if (lead_) log_.Open(LogPathOf(o_.out), o_.resume ? step_ : -1);
  // The memory plan: the largest shard's buffers, the loss sum and the gradient slots, then the
  // largest shard once; the arena must not grow after.
  const cl::Runtime& rt = *rt_;
  pass_.emplace(rt, *model_, shard_, WindowFeatureFramesFor(o_.data_options.max_missing));
  loss_sum_ = MakeTensor(rt, {1});
  Zero(rt, loss_sum_);
  gradient_sum_.emplace(rt, *model_, pass_->loss(), group_, shards_per_rank_);
  pass_->Plan(dropout_);
  if (!lead_) return;  // rank 0 validates alone
  validation_ = ValidationSet(data_.corpus, data_.validation_windows, shard_, norm_,
                              data_.data_options, data_.joints);
  if (!data_.validation_windows.empty() && validation_.empty())
    Say("note: fewer validation windows than one gradient shard (" + std::to_string(shard_) +
        "); validation is skipped");
}

// ---- The loop ----

TrainResult TrainingRun::Loop() {
  StopSignals signals;
  first_step_ = step_;
  start_ = Clock::now();
  interval_start_ = start_;
  while (step_ < o_.steps) {
    ++step_;
    const bool stop = TrainStep();
    const bool last = step_ == o_.steps || stop;
    if (step_ % o_.validate_every == 0 || last) Validate();
    if (step_ % o_.log_every == 0 || last) LogRow();
    if (step_ % o_.checkpoint_every == 0 || last) Checkpoint();
    if (stop) {
      result_.interrupted = true;
      Say("interrupted: checkpoint written at step " + std::to_string(step_) + " (" + o_.out +
          "); continue with --resume");
      break;
    }
  }
  if (step_ == first_step_ && lead_) WriteCheckpoint();  // nothing left to do; still a model
  result_.step = step_;
  result_.last_validation = validation_loss_;
  SayDone();
  return result_;
}

// ---- The step ----

// One optimiser step on the step's global batch: this rank's shards, their gradients and losses
// summed in the shard tree's order (over the ranks too), then AdamW. Returns whether some rank
// was asked to stop.
bool TrainingRun::TrainStep() {
  const int missing = DrawMissingLength(rng_, o_.data_options.max_missing, gap_draw_);
  // Every rank draws the whole global batch (the same windows whatever the number of ranks)
  // and trains on its block of shards.
  const std::vector<WindowRef> windows = sampler_->Next(global_batch_);
  // Known frames and root paths (animator control), drawn for the whole global batch from
  // (seed, step), so they do not depend on the number of ranks either.
  if (control_)
    controls_ =
        DrawWindowControls(o_.seed, step_, global_batch_, missing, o_.extra_keys, o_.known_root);
  // The stop flag is read once: a signal that comes later (e.g. during the validation) is
  // handled after the next step, which then validates, logs and checkpoints.
  const bool stop = gradient_sum_->Sum([&](int shard) { RunShard(windows, missing, shard); },
                                       StopSignals::requested());
  Accumulate(*rt_, loss_sum_, pass_->loss());
  lr_ = NoamLearningRate(o_.lr_factor, data_.config.d_model, step_, o_.warmup) *
        CooldownFactor(step_, o_.steps, o_.lr_cooldown);
  optimiser_->Step(static_cast<float>(lr_));
  ++interval_steps_;
  return stop;
}

// Forward and backward of global shard `shard` (windows [shard * shard_, ...) of the draw). The
// loss is the mean over the global batch, so that the shards' gradients sum to its gradient.
void TrainingRun::RunShard(const std::vector<WindowRef>& windows, int missing, int shard) {
  const auto first = windows.begin() + int64_t{shard} * shard_;
  std::vector<WindowControl> controls;
  if (control_)
    controls.assign(controls_.begin() + int64_t{shard} * shard_,
                    controls_.begin() + int64_t{shard} * shard_ + shard_);
  const Batch batch = MakeBatch(data_.corpus, std::vector<WindowRef>(first, first + shard_),
                                missing, norm_, data_.data_options, control_ ? &controls : nullptr);
  pass_->Upload(batch);
  // Dropout masks from (seed, step) and the shard's first row of the global batch, so they do
  // not depend on the number of ranks or shards either.
  pass_->Run(batch.frames, true, global_batch_,
             DropoutDraw{dropout_, DropoutStepKey(o_.seed, step_),
                         int64_t{shard} * shard_ * batch.frames});
}

// ---- Validation, log, checkpoints ----

// Rank 0 (the others have no validation batches): the scores of the fixed validation batches.
void TrainingRun::Validate() {
  if (validation_.empty()) return;
  const ValidationScore score = validation_.Score(*rt_, *pass_);
  validation_loss_ = score.loss;
  validation_position_ = score.position_error;
}

// A CSV row (rank 0) and the progress line for the steps since the last row.
void TrainingRun::LogRow() {
  // Every rank holds the whole batch's loss of every step (summed with the gradients).
  const double mean_loss = Download(*rt_, loss_sum_)[0] / interval_steps_;
  Zero(*rt_, loss_sum_);
  const double seconds = SecondsSince(interval_start_);
  const double samples_per_second = interval_steps_ * global_batch_ / seconds;
  const double eta = (o_.steps - step_) * seconds / interval_steps_;
  const float grad_norm = optimiser_->LastGradientNorm();
  if (lead_)
    log_.Append({step_, mean_loss, validation_loss_, validation_position_, lr_, grad_norm,
                 samples_per_second, elapsed_before_ + SecondsSince(start_)});
  Say(StepLine({step_, o_.steps, mean_loss, validation_loss_, validation_position_, lr_,
                samples_per_second, eta}));
  result_.last_loss = mean_loss;
  interval_start_ = Clock::now();
  interval_steps_ = 0;
}

void TrainingRun::Checkpoint() {
  ConfirmIdenticalWeights(group_, *rt_, *model_, *optimiser_, step_, Sayer());
  if (lead_) WriteCheckpoint();
}

// The trainer's state into the checkpoint's resume file (its AdamW step: WriteTrainingCheckpoint).
void TrainingRun::WriteCheckpoint() {
  ResumeState state;
  state.config = ModelConfigJson(data_.config);
  state.feature_layout = record_.feature_layout;
  state.rng = rng_;
  state.sampler = sampler_->position();
  state.max_missing = o_.data_options.max_missing;
  state.mirror = data_.mirror;
  state.gap_draw = gap_draw_;
  state.dropout = dropout_;
  state.seed = o_.seed;
  state.validation_loss = validation_loss_;
  state.validation_position_error = validation_position_;
  state.elapsed_seconds = elapsed_before_ + SecondsSince(start_);
  WriteTrainingCheckpoint(o_.out, step_, *model_, norm_, record_, *optimiser_, std::move(state),
                          o_.keep_checkpoints);
}

void TrainingRun::SayDone() {
  const size_t parameter_bytes = size_t(model_->parameter_count()) * sizeof(float);
  const size_t device_bytes = pass_->arena_bytes() +
                              parameter_bytes * 4 +  // values, gradients, m, v
                              parameter_bytes * gradient_sum_->gradient_slots();  // the slots
  Say("done: " + std::to_string(step_ - first_step_) + " steps in " +
      DurationText(SecondsSince(start_)) + "; model " + o_.out + ", peak device memory " +
      std::to_string(device_bytes >> 20) + " MiB");
  if (!group_.distributed() || step_ == first_step_) return;
  const double per_step = 1000.0 / double(step_ - first_step_);
  char text[200];
  std::snprintf(text, sizeof text,
                "%d ranks: all-reduce %.2f ms/step, waiting for the slower rank %.2f ms/step, "
                "gradient copies device<->host %.2f ms/step",
                group_.size(), gradient_sum_->exchange_seconds() * per_step,
                gradient_sum_->wait_seconds() * per_step, gradient_sum_->copy_seconds() * per_step);
  Say(text);
}

TrainResult TrainRank(const TrainOptions& o, const ProcessGroup& group, bool* set_up) {
  TrainingRun run(o, group);
  run.SetUp();  // bad input fails here, on every rank alike
  *set_up = true;
  run.Prepare();
  return run.Loop();
}

}  // namespace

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

}  // namespace silk
