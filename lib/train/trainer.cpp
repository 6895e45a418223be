#include "lib/train/trainer.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>
#include <string_view>

#include "dataio/mirror.h"
#include "lib/compute/dropout.h"
#include "lib/compute/elementwise.h"
#include "lib/compute/loss.h"
#include "lib/compute/optimizer.h"
#include "lib/model/model_io.h"
#include "lib/train/distributed.h"
#include "lib/train/gradient_sum.h"
#include "lib/train/reconcile.h"
#include "lib/train/resume_state.h"
#include "lib/train/shards.h"
#include "lib/train/training_log.h"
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
    const Vec3 p = GroundFrame::OfPose(pose).ToWorld(Vec3(pose[4], pose[5], pose[6]));
    for (int k = 0; k < 3; ++k) out[k] = p[k];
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

// One rank's training run, in the order it happens (read top to bottom, like llm.c's loop):
//   SetUp:   the options, the data (files, corpus, windows, model sizes), the device, model and
//            optimiser, then the resume file or fresh normalisation statistics. Bad input fails
//            here, on every rank alike.
//   Prepare: the statistics shared by the ranks, the first progress line, the log, the memory
//            plan, the validation batches.
//   Loop:    every step trains on the step's shards (TrainStep), then validates, logs and
//            checkpoints at their intervals; a stop request ends it with a checkpoint.
// Beside it: the resume file's state (resume_state.h), how the options meet a checkpoint or an
// --init-from model (reconcile.h), the sum of the shards' gradients over the ranks
// (gradient_sum.h) and the log (training_log.h).
class TrainingRun {
 public:
  TrainingRun(const TrainOptions& o, const ProcessGroup& group)
      : o_(o), group_(group), lead_(group.rank() == 0) {}

  void SetUp();
  void Prepare();
  TrainResult Loop();

 private:
  // ---- Set-up ----
  void CheckOptions() const;
  void LoadData();
  void AddMirroredTakes(const MirrorMap& map);
  void CreateModel();
  void Resume();
  void StartFresh();
  void StartFromModelFile();
  // ---- Before the first step ----
  void PlanMemory();
  void MakeValidationBatches();
  // ---- The step ----
  bool TrainStep();
  void RunShard(const std::vector<WindowRef>& windows, int missing, int shard);
  Tensor RunModel(int frames, bool backward, int loss_windows, const DropoutDraw& dropout = {});
  // ---- Validation, log, checkpoints ----
  void Validate();
  void LogRow();
  void Checkpoint();
  void ConfirmIdenticalWeights();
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

  // Data.
  Clock::time_point data_start_;
  std::vector<std::string> files_;
  CorpusLoadStats load_stats_;
  TrainingCorpus corpus_;
  TakeSplit split_;
  int window_length_ = 0;
  std::vector<WindowRef> train_windows_, validation_windows_;
  int joints_ = 0;
  // The run's data options: o_.data_options with known_mask on for animator control
  // (--extra-keys, --known-root) or when the --init-from model has it.
  DataOptions data_options_;
  bool mirror_ = false;                         // the training takes are also used mirrored
  GapDraw gap_draw_ = GapDraw::kUniform;        // --gap-draw, or the resumed checkpoint's
  double dropout_ = 0;                          // --dropout, or the resumed checkpoint's
  std::optional<silk::Checkpoint> checkpoint_;  // --resume: read in SetUp, used up by Resume
  std::optional<ResumeState> resumed_;          // --resume: the checkpoint's state
  bool control_ = false;                        // --extra-keys or --known-root above 0
  std::optional<ModelFile> init_;               // --init-from
  std::vector<WindowControl> controls_;         // this step's known frames / root path, all windows
  ModelConfig config_;
  nlohmann::json training_options_, skeleton_json_, layout_json_;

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

  // Buffers: one shard's inputs and targets, the loss; the sum of the shards' gradients.
  std::optional<Arena> arena_;
  Tensor inputs_, targets_, loss_, loss_sum_;
  std::optional<ShardGradientSum> gradient_sum_;
  std::vector<Batch> validation_batches_;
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
  CheckOptions();
  control_ = o_.extra_keys > 0 || o_.known_root > 0;
  data_options_ = o_.data_options;
  if (control_) data_options_.known_mask = true;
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
  LoadData();
  CreateModel();
  if (o_.resume)
    Resume();
  else
    StartFresh();
  group_.Agree("");  // every rank is set up: the errors of bad input are behind
}

void TrainingRun::CheckOptions() const {
  CheckDataOptions(o_.data_options);
  if (o_.batch < 1) throw Error("--batch must be at least 1");
  if (o_.shard < 1) throw Error("--shard must be at least 1");
  if (o_.steps < 1) throw Error("--steps must be at least 1");
  for (auto [name, value] : {std::pair<const char*, int64_t>{"--warmup", o_.warmup},
                             {"--checkpoint-every", o_.checkpoint_every},
                             {"--log-every", o_.log_every},
                             {"--validate-every", o_.validate_every}})
    if (value < 1)
      throw Error(std::string(name) + " must be at least 1, not " + std::to_string(value));
  if (o_.validation_windows < 0) throw Error("--validation-windows must not be negative");
  if (o_.dropout) RequireDropoutOption(*o_.dropout);
  if (o_.lr_cooldown < 0 || o_.lr_cooldown > o_.steps)
    throw Error("--lr-cooldown must be 0..--steps (" + std::to_string(o_.steps) + "), not " +
                std::to_string(o_.lr_cooldown));
  for (auto [name, value] : {std::pair<const char*, double>{"--extra-keys", o_.extra_keys},
                             {"--known-root", o_.known_root}})
    if (!(value >= 0.0 && value <= 1.0))
      throw Error(std::string(name) + " is a probability: 0..1, not " + std::to_string(value));
  if ((o_.extra_keys > 0 || o_.known_root > 0) && o_.data_options.fill != MissingFill::kZeros)
    throw Error("--extra-keys / --known-root need --fill zeros");
  if (!o_.init_from.empty() && o_.resume)
    throw Error(
        "--init-from starts a new run: it cannot go with --resume (the checkpoint has "
        "the weights)");
}

void TrainingRun::LoadData() {
  data_start_ = Clock::now();
  files_ = SelectBvhFiles(o_.data, o_.subjects);
  // Files of other rigs are retargeted onto the fine-tuned model's skeleton, else onto the first
  // file's (which every MPI rank must take the same, whatever its share of the files).
  std::unique_ptr<TrainingSkeleton> onto;
  if (init_) {
    onto = std::make_unique<TrainingSkeleton>();
    onto->skeleton = ModelSkeletonOf(*init_, o_.init_from);
    onto->rig = ModelFeatureRigOf(*init_, o_.init_from);
    onto->fps = ModelFramesPerSecond(*init_);
    onto->profile = ModelRigProfile(*init_, o_.init_from);
  } else if (group_.distributed()) {
    onto = std::make_unique<TrainingSkeleton>(TrainingSkeletonOfFile(files_.front()));
  }
  if (group_.distributed()) {
    // Each rank first fills the feature cache for its share of the files (entries are written
    // atomically), so that every file is parsed once, in parallel; then all load from the cache.
    std::vector<std::string> share;
    for (size_t i = group_.rank(); i < files_.size(); i += group_.size())
      share.push_back(files_[i]);
    if (!share.empty())
      LoadTrainingCorpus(share, CachePathOf(o_.out), o_.data_options, nullptr, onto.get());
    group_.Agree("");
  }
  corpus_ =
      LoadTrainingCorpus(files_, CachePathOf(o_.out), o_.data_options, &load_stats_, onto.get());
  split_ = SplitTakes(corpus_, o_.validation_takes);
  if (const std::optional<MirrorMap> map = MirrorMapOfRun(
          o_.mirror, resumed_ ? &*resumed_ : nullptr, corpus_.skeleton, corpus_.rig, Sayer())) {
    mirror_ = true;
    AddMirroredTakes(*map);
  }
  window_length_ = WindowLengthFor(o_.data_options.max_missing);
  train_windows_ =
      MakeWindows(corpus_, split_.train, o_.data_options.window_offset, window_length_);
  if (train_windows_.empty())
    throw Error("no training windows: every training take is shorter than " +
                std::to_string(window_length_) + " frames");
  const std::vector<WindowRef> all =
      MakeWindows(corpus_, split_.validation, o_.data_options.window_offset, window_length_);
  const size_t keep = std::min(all.size(), static_cast<size_t>(o_.validation_windows));
  for (size_t i = 0; i < keep; ++i) validation_windows_.push_back(all[i * all.size() / keep]);

  joints_ = corpus_.skeleton.joint_count();
  config_ = o_.sizes;
  if (init_)
    AdoptInitFromSizes(*init_, o_.init_from, corpus_.skeleton, corpus_.rig, &config_,
                       &data_options_);
  config_.d_in = InputFeatureCount(joints_, data_options_);
  config_.d_out = OutputFeatureCount(joints_, data_options_);
  config_.keypos = data_options_.keyframe_position;
  config_.Validate();

  global_batch_ = o_.batch * group_.size();
  shard_ = ShardWindows(o_.batch, o_.shard);
  shards_per_rank_ = o_.batch / shard_;
  total_shards_ = shards_per_rank_ * group_.size();

  training_options_ = {{"batch", o_.batch},
                       {"steps", o_.steps},
                       {"warmup", o_.warmup},
                       {"lr_factor", o_.lr_factor},
                       {"seed", o_.seed},
                       {"window_offset", o_.data_options.window_offset},
                       {"max_missing", o_.data_options.max_missing},
                       {"subjects", FormatSubjectList(o_.subjects)},
                       {"files", files_.size()},
                       {"train_windows", train_windows_.size()},
                       {"validation_windows", validation_windows_.size()}};
  if (mirror_) training_options_["mirror"] = true;
  if (o_.lr_cooldown > 0) training_options_["lr_cooldown"] = o_.lr_cooldown;
  const ResumeState* resumed = resumed_ ? &*resumed_ : nullptr;
  gap_draw_ = GapDrawOfRun(o_.gap_draw, resumed, Sayer());
  training_options_["gap_draw"] = GapDrawName(gap_draw_);
  dropout_ = DropoutOfRun(o_.dropout, resumed, Sayer());
  if (dropout_ > 0) training_options_["dropout"] = dropout_;
  if (control_) {
    training_options_["extra_keys"] = o_.extra_keys;
    training_options_["known_root"] = o_.known_root;
  }
  if (init_) RecordInitFrom(*init_, o_.init_from, &training_options_);
  nlohmann::json validation_names = nlohmann::json::array();
  for (int t : split_.validation) validation_names.push_back(corpus_.takes[t].name);
  training_options_["validation_takes"] = validation_names;
  skeleton_json_ = SkeletonJson(corpus_.skeleton);
  layout_json_ = FeatureLayoutJson(corpus_.skeleton, corpus_.rig, data_options_);
}

// A mirrored copy of every training take, after them in the corpus and in split_.train (so the
// windows of the unmirrored takes keep their indices).
void TrainingRun::AddMirroredTakes(const MirrorMap& map) {
  const std::vector<int> originals = split_.train;
  for (int t : originals) {
    Take mirrored = corpus_.takes[t];
    mirrored.name += " (mirrored)";
    std::vector<double> row(mirrored.poses.cols());
    for (Eigen::Index f = 0; f < mirrored.poses.rows(); ++f) {
      MirrorPose(map, corpus_.rig, corpus_.takes[t].poses.row(f).data(), row.data());
      // Rounded to float32 as the cached poses are, so every run sees the same numbers.
      for (size_t k = 0; k < row.size(); ++k)
        mirrored.poses(f, static_cast<Eigen::Index>(k)) = static_cast<float>(row[k]);
    }
    split_.train.push_back(static_cast<int>(corpus_.takes.size()));
    corpus_.takes.push_back(std::move(mirrored));
  }
}

void TrainingRun::CreateModel() {
  rt_.emplace(cl::SelectDeviceForRank(o_.device, group_.local_rank()));
  model_.emplace(*rt_, config_);
  model_->Initialize(o_.seed);
  optimiser_.emplace(*rt_, model_->OptimizerParameters());
  sampler_.emplace(train_windows_, o_.seed);
  rng_.seed(o_.seed * 0x9E3779B97F4A7C15ULL + 1);
}

void TrainingRun::Resume() {
  const silk::Checkpoint& checkpoint = *checkpoint_;
  const ResumeFile& resume = checkpoint.resume;
  const ResumeState& s = *resumed_;
  CheckCheckpointFitsRun(s, ModelConfigJson(config_), layout_json_, resume_path_);
  std::map<std::string, HostTensor> weights;
  for (auto& [name, t] : checkpoint.model.tensors)
    if (name.rfind("norm.", 0) != 0) weights[name] = t;
  model_->ImportWeights(weights);
  // A fine-tune (--init-from) counts AdamW's steps from 0 while `step` goes on from the file.
  optimiser_->LoadState(resume.tensors.at("adam.m").data, resume.tensors.at("adam.v").data,
                        s.adam_step.value_or(resume.step));
  sampler_->Seek(
      ResumedSamplerPosition(s, mirror_, o_.data_options.max_missing, window_length_, Sayer()));
  rng_ = s.rng;
  norm_ = NormalisationOf(checkpoint.model);
  CarryInitFrom(checkpoint.model.meta.training_options, &training_options_);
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
  norm_ = ComputeNormalisation(corpus_, train_windows_, data_options_);
  // The model and resume files hold float32 statistics: train with exactly those, so that a
  // resumed run (and inference) normalises with the same numbers as this one.
  for (std::vector<double>* v :
       {&norm_.input_mean, &norm_.input_std, &norm_.output_mean, &norm_.output_std})
    for (double& x : *v) x = static_cast<float>(x);
}

// --init-from: the file's weights, statistics and step, and AdamW's moments when MODEL.resume
// lies next to it at the same step (lib/train/reconcile.h).
void TrainingRun::StartFromModelFile() {
  model_->ImportWeights(InitFromWeights(*init_, o_.init_from, config_));
  if (const std::optional<AdamMoments> moments =
          InitFromMoments(*init_, o_.init_from, *model_, optimiser_->parameter_count(), Sayer())) {
    optimiser_->LoadState(moments->m, moments->v, moments->step);
    Say("AdamW moments and step from " + ResumePathOf(o_.init_from));
  }
  norm_ = InitFromNormalisation(*init_, o_.init_from, joints_, data_options_, config_.d_in);
  step_ = init_->meta.training_step;
  Say("starting from " + o_.init_from + " (step " + std::to_string(step_) + ", " +
      std::to_string(config_.d_in - InitFromInputColumns(*init_)) + " new input columns at zero)");
}

// ---- Before the first step ----

void TrainingRun::Prepare() {
  if (!o_.resume && !init_) BroadcastNormalisation(group_, &norm_);
  training_options_["batch"] = global_batch_;
  training_options_["shard"] = shard_;
  if (group_.distributed()) training_options_["ranks"] = group_.size();
  std::string ranks, shards;
  if (group_.distributed())
    ranks = "; " + std::to_string(group_.size()) + " ranks of batch " + std::to_string(o_.batch) +
            " (" + std::to_string(global_batch_) + " windows a step)";
  if (total_shards_ > 1)
    shards = "; " + std::to_string(total_shards_) + " gradient shards of " +
             std::to_string(shard_) + " windows";
  Say(std::to_string(files_.size()) + " files (" + std::to_string(load_stats_.from_cache) +
      " from cache) in " + Duration(SecondsSince(data_start_)) + "; " +
      (mirror_ ? std::to_string(split_.train.size() / 2) + " training takes and their mirror "
                                                           "images, "
               : std::to_string(split_.train.size()) + " training takes, ") +
      std::to_string(train_windows_.size()) + " windows; " +
      std::to_string(validation_windows_.size()) + " validation windows; " + config_.preset +
      " model, " + std::to_string(model_->parameter_count()) + " parameters on " +
      rt_->device().device_name + ranks + shards);
  // Rank 0 keeps the rows of the steps already made (a resumed run makes the later ones again).
  if (lead_) log_.Open(LogPathOf(o_.out), o_.resume ? step_ : -1);
  PlanMemory();
  MakeValidationBatches();
}

// The largest shard once, then the arena must not grow.
void TrainingRun::PlanMemory() {
  const cl::Runtime& rt = *rt_;
  const int max_frames = WindowFeatureFramesFor(o_.data_options.max_missing);
  inputs_ = MakeTensor(rt, {int64_t{shard_} * max_frames, config_.d_in});
  targets_ = MakeTensor(rt, {int64_t{shard_} * max_frames, config_.d_out});
  loss_ = MakeTensor(rt, {1});
  loss_sum_ = MakeTensor(rt, {1});
  Zero(rt, loss_sum_);
  gradient_sum_.emplace(rt, *model_, loss_, group_, shards_per_rank_);
  arena_.emplace(rt);
  Zero(rt, inputs_);
  Zero(rt, targets_);
  // With dropout the backward holds one more tensor: plan with it.
  RunModel(max_frames, true, shard_, DropoutDraw{dropout_, 0, 0});
  arena_->set_growth_allowed(false);
  rt.Finish();
}

// Fixed batches of one shard at three gap lengths (the same whatever the number of ranks).
void TrainingRun::MakeValidationBatches() {
  if (!lead_) return;
  for (int missing : {5, 15, 30}) {
    for (size_t begin = 0; begin + shard_ <= validation_windows_.size(); begin += shard_) {
      std::vector<WindowRef> part(validation_windows_.begin() + begin,
                                  validation_windows_.begin() + begin + shard_);
      validation_batches_.push_back(MakeBatch(corpus_, part, missing, norm_, data_options_));
    }
  }
  if (!validation_windows_.empty() && validation_batches_.empty())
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
  const bool stop =
      gradient_sum_->Sum([&](int shard) { RunShard(windows, missing, shard); }, g_stop_requested);
  Accumulate(*rt_, loss_sum_, loss_);
  lr_ = NoamLearningRate(o_.lr_factor, config_.d_model, step_, o_.warmup) *
        CooldownFactor(step_, o_.steps, o_.lr_cooldown);
  optimiser_->Step(static_cast<float>(lr_));
  ++interval_steps_;
  return stop;
}

// Forward and backward of global shard `shard` (windows [shard * shard_, ...) of the draw).
void TrainingRun::RunShard(const std::vector<WindowRef>& windows, int missing, int shard) {
  const auto first = windows.begin() + int64_t{shard} * shard_;
  std::vector<WindowControl> controls;
  if (control_)
    controls.assign(controls_.begin() + int64_t{shard} * shard_,
                    controls_.begin() + int64_t{shard} * shard_ + shard_);
  const Batch batch = MakeBatch(corpus_, std::vector<WindowRef>(first, first + shard_), missing,
                                norm_, data_options_, control_ ? &controls : nullptr);
  const int64_t rows = int64_t{shard_} * batch.frames;
  Upload(*rt_, TensorOver(inputs_.buffer, 0, {rows, config_.d_in}), batch.inputs);
  Upload(*rt_, TensorOver(targets_.buffer, 0, {rows, config_.d_out}), batch.outputs);
  // Dropout masks from (seed, step) and the shard's first row of the global batch, so they do
  // not depend on the number of ranks or shards either.
  RunModel(batch.frames, true, global_batch_,
           DropoutDraw{dropout_, DropoutStepKey(o_.seed, step_),
                       int64_t{shard} * shard_ * batch.frames});
}

// One shard of `frames`-frame windows from inputs_/targets_ through the model; the loss into
// loss_. The loss is the mean over the rows of `loss_windows` windows: the global batch in
// training, so that the shards' gradients sum to the gradient of the whole batch.
Tensor TrainingRun::RunModel(int frames, bool backward, int loss_windows,
                             const DropoutDraw& dropout) {
  const int64_t rows = int64_t{shard_} * frames;
  Tensor x = TensorOver(inputs_.buffer, 0, {rows, config_.d_in});
  Tensor target = TensorOver(targets_.buffer, 0, {rows, config_.d_out});
  arena_->Reset();
  Tensor y = model_->Forward(*arena_, x, shard_, frames, dropout);
  const float n = float(int64_t{loss_windows} * frames * config_.d_out);
  L1LossForward(*rt_, y, target, nullptr, n, loss_);
  if (backward) {
    Tensor dy = arena_->Alloc({rows, config_.d_out});
    L1LossBackward(*rt_, y, target, nullptr, n, dy);
    model_->Backward(*arena_, dy);
  }
  return y;
}

// ---- Validation, log, checkpoints ----

// Rank 0: the L1 loss and position error of the fixed validation batches (means over them).
void TrainingRun::Validate() {
  if (validation_batches_.empty()) return;
  const cl::Runtime& rt = *rt_;
  double l1 = 0, position = 0;
  for (const Batch& b : validation_batches_) {
    Upload(rt, TensorOver(inputs_.buffer, 0, {int64_t{b.batch} * b.frames, config_.d_in}),
           b.inputs);
    Upload(rt, TensorOver(targets_.buffer, 0, {int64_t{b.batch} * b.frames, config_.d_out}),
           b.outputs);
    const Tensor y = RunModel(b.frames, false, b.batch);
    l1 += Download(rt, loss_)[0];
    position += MissingFramePositionError(Download(rt, y), b, norm_, joints_);
  }
  const double n = static_cast<double>(validation_batches_.size());
  validation_loss_ = l1 / n;
  validation_position_ = position / n;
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
  if (!o_.quiet && lead_) {
    char validation_text[64] = "-";  // no validation yet
    if (validation_loss_ >= 0)
      std::snprintf(validation_text, sizeof validation_text, "%.4f (%.2f cm)", validation_loss_,
                    validation_position_);
    char line[256];
    std::snprintf(line, sizeof line,
                  "step %lld/%lld  loss %.4f  val %s  lr %.2e  %.0f samples/s  ETA %s",
                  static_cast<long long>(step_), static_cast<long long>(o_.steps), mean_loss,
                  validation_text, lr_, samples_per_second, Duration(eta).c_str());
    std::cerr << "silk train: " << line << "\n";
  }
  result_.last_loss = mean_loss;
  interval_start_ = Clock::now();
  interval_steps_ = 0;
}

void TrainingRun::Checkpoint() {
  ConfirmIdenticalWeights();
  if (lead_) WriteCheckpoint();
}

// Every rank adds the same sums in the same order, so the weights stay identical; each
// checkpoint confirms it (and should they ever differ, carries on with rank 0's).
void TrainingRun::ConfirmIdenticalWeights() {
  if (!group_.distributed()) return;
  std::vector<float> values = Download(*rt_, model_->flat_values());
  const uint64_t hash = std::hash<std::string_view>{}(std::string_view(
      reinterpret_cast<const char*>(values.data()), values.size() * sizeof(float)));
  uint64_t lowest, highest;
  group_.MinMax(hash, &lowest, &highest);
  if (lowest == highest) return;
  Say("warning: the ranks' weights differ at step " + std::to_string(step_) +
      "; going on with rank 0's");
  group_.Broadcast(values.data(), values.size());
  Upload(*rt_, model_->flat_values(), values);
  std::vector<float> m, v;
  optimiser_->SaveState(&m, &v);
  group_.Broadcast(m.data(), m.size());
  group_.Broadcast(v.data(), v.size());
  optimiser_->LoadState(m, v, optimiser_->step());
}

void TrainingRun::WriteCheckpoint() {
  ResumeState state;
  state.config = ModelConfigJson(config_);
  state.feature_layout = layout_json_;
  state.rng = rng_;
  state.sampler = sampler_->position();
  state.max_missing = o_.data_options.max_missing;
  state.mirror = mirror_;
  state.gap_draw = gap_draw_;
  state.dropout = dropout_;
  state.seed = o_.seed;
  state.adam_step = optimiser_->step();
  state.validation_loss = validation_loss_;
  state.validation_position_error = validation_position_;
  state.elapsed_seconds = elapsed_before_ + SecondsSince(start_);
  ResumeFile resume;
  resume.step = step_;
  resume.state = ResumeStateJson(state);
  std::vector<float> m, v;
  optimiser_->SaveState(&m, &v);
  resume.tensors["adam.m"] = FlatTensor(std::move(m));
  resume.tensors["adam.v"] = FlatTensor(std::move(v));
  ModelFile file =
      MakeModelFile(*model_, norm_, skeleton_json_, layout_json_, step_, training_options_);
  // The model file (as M.next), then the resume file naming its tensors, then the rename: a kill
  // at any point leaves a pair that LoadCheckpoint reads (lib/train/checkpoint.h).
  SaveCheckpoint(o_.out, file, std::move(resume));
  if (o_.keep_checkpoints) SaveModelFile(KeptCheckpointPathOf(o_.out, step_), file);
}

void TrainingRun::SayDone() {
  const size_t parameter_bytes = size_t(model_->parameter_count()) * sizeof(float);
  const size_t device_bytes = arena_->reserved_bytes() +
                              parameter_bytes * 4 +  // values, gradients, m, v
                              parameter_bytes * gradient_sum_->gradient_slots();  // the slots
  Say("done: " + std::to_string(step_ - first_step_) + " steps in " +
      Duration(SecondsSince(start_)) + "; model " + o_.out + ", peak device memory " +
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
