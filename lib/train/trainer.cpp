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
#include <memory>
#include <optional>
#include <sstream>
#include <string_view>

#include "dataio/mirror.h"
#include "lib/compute/dropout.h"
#include "lib/compute/elementwise.h"
#include "lib/compute/loss.h"
#include "lib/compute/optimizer.h"
#include "lib/model/model_io.h"
#include "lib/train/distributed.h"
#include "lib/train/shards.h"
#include "lib/util/atomic_file.h"
#include "lib/util/error.h"
#include "lib/util/sha256.h"
#include "lib/util/text.h"

namespace silk {

namespace {

// A resume state the trainer can read, else one error naming the file and the key: each key
// that WriteCheckpoint writes has its type (the optional ones come from older checkpoints, which
// lack them), and gap_draw names a draw. Read once, before any of it is used.
void CheckResumeState(const nlohmann::json& state, const std::string& resume_path) {
  using Json = nlohmann::json;
  const auto damaged = [&](const std::string& what) {
    return Error(resume_path + ": " + what + " (a damaged resume file)");
  };
  if (!state.is_object()) throw damaged("the state is not a JSON object");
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
}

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
  std::optional<MirrorMap> MirrorMapOfThisRun() const;
  void AddMirroredTakes(const MirrorMap& map);
  void CreateModel();
  void Resume();
  void StartFresh();
  void StartFromModelFile();
  // ---- Before the first step ----
  void OpenLog();
  void PlanMemory();
  void MakeValidationBatches();
  // ---- The step ----
  bool TrainStep();
  void SumShards(const std::vector<WindowRef>& windows, int missing, ShardRange node, int depth);
  void RunShard(const std::vector<WindowRef>& windows, int missing, int shard);
  Tensor RunModel(int frames, bool backward, int loss_windows, const DropoutDraw& dropout = {});
  bool SumOverRanks(const std::vector<WindowRef>& windows, int missing);
  void FixedOrderSum(size_t width);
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

  // Buffers: one shard's inputs and targets, the loss, the partial sums of the shard tree.
  std::optional<Arena> arena_;
  Tensor inputs_, targets_, loss_, loss_sum_, loss_slots_;
  std::vector<Tensor> gradient_slots_;
  std::vector<Batch> validation_batches_;
  std::ofstream log_;

  // Several ranks: this rank's tree nodes, the floats each rank sends, the exchange buffers.
  std::vector<ShardRange> my_nodes_;
  std::vector<size_t> node_counts_, send_counts_;
  std::vector<float> send_, gathered_, summed_;
  bool pairwise_ = false;  // 2 ranks, one node each: MPI_Allreduce is exact
  double allreduce_seconds_ = 0, wait_seconds_ = 0, copy_seconds_ = 0;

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
    CheckResumeState(checkpoint_->resume.state, resume_path_);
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
  if (const std::optional<MirrorMap> map = MirrorMapOfThisRun()) {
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
  if (init_) {
    // The sizes are the file's; its feature switches must be this run's (except the mask,
    // which a fine-tune may add).
    const ModelConfig file_config = ConfigOf(init_->meta);
    config_.preset = file_config.preset;
    config_.d_model = file_config.d_model;
    config_.layers = file_config.layers;
    config_.heads = file_config.heads;
    config_.d_ff = file_config.d_ff;
    if (DataOptionsOf(init_->meta).known_mask) data_options_.known_mask = true;
    auto strip = [](nlohmann::json layout) {
      for (const char* key : {"known_mask", "known_mask_columns", "d_in"}) layout.erase(key);
      return layout;
    };
    const nlohmann::json mine =
        strip(FeatureLayoutJson(corpus_.skeleton, corpus_.rig, data_options_));
    const nlohmann::json theirs = strip(init_->meta.feature_layout);
    for (auto it = mine.begin(); it != mine.end(); ++it)
      if (!theirs.contains(it.key()) || theirs.at(it.key()) != it.value())
        throw Error("--init-from " + o_.init_from + ": the model's feature layout has " + it.key() +
                    " = " + (theirs.contains(it.key()) ? theirs.at(it.key()).dump() : "(none)") +
                    ", this run " + it.value().dump() + " (pass the switches it was trained with)");
    CheckCompatible(init_->meta, SkeletonJson(corpus_.skeleton), init_->meta.feature_layout);
  }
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
  // --gap-draw as given; without it a new run draws inverse (measured to help, docs/training.md
  // "Measured decisions") and a resumed one as its checkpoint did (a checkpoint without the key
  // drew uniformly).
  if (o_.resume) {
    const GapDraw resumed =
        ParseGapDraw(checkpoint_->resume.state.value("gap_draw", std::string("uniform")));
    gap_draw_ = o_.gap_draw.value_or(resumed);
    if (gap_draw_ != resumed)
      Say(std::string("the checkpoint drew its gap lengths ") + GapDrawName(resumed) +
          "; going on with --gap-draw " + GapDrawName(gap_draw_));
  } else {
    gap_draw_ = o_.gap_draw.value_or(GapDraw::kInverse);
  }
  training_options_["gap_draw"] = GapDrawName(gap_draw_);
  // --dropout as given, else 0 for a new run and the checkpoint's for a resumed one (one from
  // before the option had none).
  const double resumed_dropout = o_.resume ? checkpoint_->resume.state.value("dropout", 0.0) : 0.0;
  dropout_ = o_.dropout.value_or(resumed_dropout);
  if (o_.resume && dropout_ != resumed_dropout)
    Say("the checkpoint trained with dropout " + ShortNumber(resumed_dropout) +
        "; going on with --dropout " + ShortNumber(dropout_));
  if (dropout_ > 0) training_options_["dropout"] = dropout_;
  if (control_) {
    training_options_["extra_keys"] = o_.extra_keys;
    training_options_["known_root"] = o_.known_root;
  }
  if (init_) {
    // By file name and checksum: the path is the training machine's and means nothing elsewhere.
    training_options_["init_from"] = std::filesystem::path(o_.init_from).filename().string();
    training_options_["init_from_sha256"] = Sha256HexOfFile(o_.init_from);
    training_options_["init_from_step"] = init_->meta.training_step;
  }
  nlohmann::json validation_names = nlohmann::json::array();
  for (int t : split_.validation) validation_names.push_back(corpus_.takes[t].name);
  training_options_["validation_takes"] = validation_names;
  skeleton_json_ = SkeletonJson(corpus_.skeleton);
  layout_json_ = FeatureLayoutJson(corpus_.skeleton, corpus_.rig, data_options_);
}

// The rig's left/right pairing when this run trains on mirrored takes: --mirror on / off as
// given; auto: a resumed run as its checkpoint was, a new one when the rig is left/right
// symmetric (else one line saying why not).
std::optional<MirrorMap> TrainingRun::MirrorMapOfThisRun() const {
  const bool automatic = o_.mirror == MirrorMode::kAuto;
  if (o_.mirror == MirrorMode::kOff ||
      (automatic && o_.resume && !checkpoint_->resume.state.value("mirror", false)))
    return std::nullopt;
  // A resumed run that mirrored mirrors again: an asymmetric rig is then an error, as with on.
  std::string why_not;
  std::optional<MirrorMap> map = MirrorMapFor(o_.resume ? MirrorMode::kOn : o_.mirror,
                                              corpus_.skeleton, corpus_.rig, "--mirror", &why_not);
  if (!map) Say("training without mirrored takes (--mirror auto): " + why_not);
  return map;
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
  const nlohmann::json& s = resume.state;
  if (s.at("config") != ModelConfigJson(config_))
    throw Error(resume_path_ + " is for a model of other sizes: " + s.at("config").dump() +
                " (this run: " + ModelConfigJson(config_).dump() + ")");
  if (s.at("feature_layout") != layout_json_)
    throw Error(resume_path_ + " was trained with another feature layout or skeleton");
  std::map<std::string, HostTensor> weights;
  for (auto& [name, t] : checkpoint.model.tensors)
    if (name.rfind("norm.", 0) != 0) weights[name] = t;
  model_->ImportWeights(weights);
  // A fine-tune (--init-from) counts AdamW's steps from 0 while `step` goes on from the file.
  optimiser_->LoadState(resume.tensors.at("adam.m").data, resume.tensors.at("adam.v").data,
                        s.value("adam_step", resume.step));
  // A checkpoint from before --max-missing existed was trained with the design's 30.
  const int resumed_max_missing = s.value("max_missing", kMaxMissing);
  const bool resumed_mirror = s.value("mirror", false);
  if (resumed_mirror != mirror_) {
    // Twice or half the windows: the saved position means nothing either.
    sampler_->Seek({s.at("sampler_epoch").get<uint64_t>() + 1, 0});
    Say(std::string("the checkpoint was trained ") + (resumed_mirror ? "with" : "without") +
        " --mirror; going on " + (mirror_ ? "with" : "without") + " it (a new epoch)");
  } else if (resumed_max_missing == o_.data_options.max_missing) {
    sampler_->Seek({s.at("sampler_epoch").get<uint64_t>(), s.at("sampler_index").get<uint64_t>()});
  } else {
    // Other windows, so the saved position means nothing: start the next epoch of these.
    sampler_->Seek({s.at("sampler_epoch").get<uint64_t>() + 1, 0});
    Say("the checkpoint was trained with --max-missing " + std::to_string(resumed_max_missing) +
        "; going on with " + std::to_string(o_.data_options.max_missing) + " (" +
        std::to_string(window_length_) + "-frame windows, a new epoch)");
  }
  std::istringstream rng_text(s.at("rng").get<std::string>());
  if (!(rng_text >> rng_))
    throw Error(resume_path_ + ": rng is not a generator state (a damaged resume file)");
  norm_ = NormalisationOf(checkpoint.model);
  // A resumed fine-tune goes on saying where it started (--init-from is not repeated).
  for (const char* key : {"init_from", "init_from_sha256", "init_from_step"}) {
    const nlohmann::json& options = checkpoint.model.meta.training_options;
    if (options.contains(key)) training_options_[key] = options.at(key);
  }
  step_ = resume.step;
  validation_loss_ = s.value("validation_loss", -1.0);
  validation_position_ = s.value("validation_position_error", -1.0);
  elapsed_before_ = s.value("elapsed_seconds", 0.0);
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

// --init-from: the file's weights (the input columns it lacks get zero weights, so step 0
// computes the file's function), statistics and step; AdamW's moments too when MODEL.resume
// lies next to it at the same step.
void TrainingRun::StartFromModelFile() {
  namespace fs = std::filesystem;
  std::map<std::string, HostTensor> weights;
  for (const auto& [name, t] : init_->tensors)
    if (name.rfind("norm.", 0) != 0) weights[name] = t;
  HostTensor& inp = weights.at("inp.weight");
  const int64_t old_in = inp.shape.at(1);
  if (old_in > config_.d_in)
    throw Error("--init-from " + o_.init_from + ": its input has " + std::to_string(old_in) +
                " columns, more than this run's " + std::to_string(config_.d_in));
  if (old_in < config_.d_in) {
    std::vector<float> padded(static_cast<size_t>(config_.d_model) * config_.d_in, 0.0f);
    for (int r = 0; r < config_.d_model; ++r)
      std::copy(inp.data.begin() + r * old_in, inp.data.begin() + (r + 1) * old_in,
                padded.begin() + static_cast<size_t>(r) * config_.d_in);
    inp = HostTensor({config_.d_model, config_.d_in}, std::move(padded));
  }
  model_->ImportWeights(weights);
  // The run's AdamW moments when MODEL.resume lies next to it at the same step: the fine-tune
  // then continues that optimiser (the new columns' moments start at zero) instead of a fresh
  // one, whose first bias-corrected steps move every weight by about lr.
  const std::string init_resume = ResumePathOf(o_.init_from);
  if (fs::exists(init_resume)) {
    const ResumeFile r = LoadResumeFile(init_resume);
    if (r.step != init_->meta.training_step) {
      Say(init_resume + " is at step " + std::to_string(r.step) + ", the model at " +
          std::to_string(init_->meta.training_step) + ": AdamW starts afresh");
    } else {
      const std::vector<float>& old_m = r.tensors.at("adam.m").data;
      const std::vector<float>& old_v = r.tensors.at("adam.v").data;
      std::vector<float> m(static_cast<size_t>(optimiser_->parameter_count()), 0.0f);
      std::vector<float> v(m.size(), 0.0f);
      size_t from = 0, to = 0;
      for (const SilkModel::Parameter& p : model_->parameters()) {
        const size_t n = static_cast<size_t>(p.value.numel());
        const bool input = p.name == "inp.weight";
        const size_t old_n = input ? static_cast<size_t>(config_.d_model) * old_in : n;
        if (from + old_n > old_m.size() || old_v.size() != old_m.size())
          throw Error(init_resume + ": its AdamW moments do not fit " + o_.init_from);
        if (input) {
          for (int row = 0; row < config_.d_model; ++row)
            for (int64_t c = 0; c < old_in; ++c) {
              m[to + row * config_.d_in + c] = old_m[from + row * old_in + c];
              v[to + row * config_.d_in + c] = old_v[from + row * old_in + c];
            }
        } else {
          std::copy(old_m.begin() + from, old_m.begin() + from + n, m.begin() + to);
          std::copy(old_v.begin() + from, old_v.begin() + from + n, v.begin() + to);
        }
        from += old_n;
        to += n;
      }
      if (from != old_m.size())
        throw Error(init_resume + ": its AdamW moments do not fit " + o_.init_from);
      optimiser_->LoadState(m, v, r.state.value("adam_step", r.step));
      Say("AdamW moments and step from " + init_resume);
    }
  }
  norm_ = NormalisationOf(*init_);
  ExtendNormalisationForMask(joints_, data_options_, &norm_);
  if (static_cast<int>(norm_.input_mean.size()) != config_.d_in)
    throw Error("--init-from " + o_.init_from + ": its input statistics have " +
                std::to_string(norm_.input_mean.size()) + " values, this run needs " +
                std::to_string(config_.d_in));
  step_ = init_->meta.training_step;
  Say("starting from " + o_.init_from + " (step " + std::to_string(step_) + ", " +
      std::to_string(config_.d_in - old_in) + " new input columns at zero)");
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
  OpenLog();
  PlanMemory();
  MakeValidationBatches();
}

void TrainingRun::OpenLog() {
  if (!lead_) return;
  // Keep the rows of steps already made (a resumed run rewrites what came after). A row cut
  // short by a kill, a blank or foreign line is dropped, not parsed.
  const std::string log_path = LogPathOf(o_.out);
  const std::string header =
      "step,loss,validation_loss,validation_position_error,lr,grad_norm,samples_per_second,"
      "elapsed_seconds";
  const auto commas = std::count(header.begin(), header.end(), ',');
  std::string text = header + "\n";
  std::ifstream old(log_path);
  std::string line;
  if (o_.resume && std::getline(old, line)) {
    while (std::getline(old, line)) {
      if (std::count(line.begin(), line.end(), ',') != commas) continue;
      char* end = nullptr;
      const long long row_step = std::strtoll(line.c_str(), &end, 10);
      if (end == line.c_str() || *end != ',' || row_step < 1 || row_step > step_) continue;
      text += line + "\n";
    }
  }
  WriteFileAtomically(log_path, text);
  log_.open(log_path, std::ios::app);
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
  // The partial sums of the shard tree (SumShards): one per level below the largest node this
  // rank sums on its device.
  const int depth = ShardTreeDepth(shards_per_rank_);
  for (int i = 0; i < depth; ++i)
    gradient_slots_.push_back(MakeTensor(rt, {model_->parameter_count()}));
  loss_slots_ = MakeTensor(rt, {std::max(depth, 1)});
  arena_.emplace(rt);
  Zero(rt, inputs_);
  Zero(rt, targets_);
  // With dropout the backward holds one more tensor: plan with it.
  RunModel(max_frames, true, shard_, DropoutDraw{dropout_, 0, 0});
  arena_->set_growth_allowed(false);
  rt.Finish();

  if (!group_.distributed()) return;
  // Several ranks: each sends the sums of its nodes of the shard tree (gradients and loss) and
  // its stop flag to rank 0, which adds them in the tree's order and broadcasts the result.
  for (int r = 0; r < group_.size(); ++r) {
    const std::vector<ShardRange> nodes =
        ShardTreeNodesIn(total_shards_, r * shards_per_rank_, (r + 1) * shards_per_rank_);
    if (r == group_.rank()) my_nodes_ = nodes;
    node_counts_.push_back(nodes.size());
    send_counts_.push_back(nodes.size() * (model_->parameter_count() + 1) + 1);
  }
  pairwise_ = group_.size() == 2 && node_counts_[0] == 1 && node_counts_[1] == 1;
  send_.resize(send_counts_[group_.rank()]);
  if (lead_) {
    size_t total = 0;
    for (size_t count : send_counts_) total += count;
    gathered_.resize(total);
  }
  summed_.resize(model_->parameter_count() + 2);  // gradients, loss, stop flag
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
  bool stop;
  if (group_.distributed()) {
    stop = SumOverRanks(windows, missing);
  } else {
    SumShards(windows, missing, {0, total_shards_}, 0);
    // Read the flag once: a signal that comes later (e.g. during the validation) is handled
    // after the next step, which then validates, logs and checkpoints.
    stop = g_stop_requested;
  }
  Accumulate(*rt_, loss_sum_, loss_);
  lr_ = NoamLearningRate(o_.lr_factor, config_.d_model, step_, o_.warmup) *
        CooldownFactor(step_, o_.steps, o_.lr_cooldown);
  optimiser_->Step(static_cast<float>(lr_));
  ++interval_steps_;
  return stop;
}

// The gradients and loss of the shards of `node`, summed as the shard tree does, into the
// model's gradient buffer and loss_. The left half's sum waits in slot `depth` while the right
// half runs (every backward overwrites the gradient buffer).
void TrainingRun::SumShards(const std::vector<WindowRef>& windows, int missing, ShardRange node,
                            int depth) {
  if (node.hi - node.lo == 1) {
    RunShard(windows, missing, node.lo);
    return;
  }
  const cl::Runtime& rt = *rt_;
  const Tensor grads = model_->flat_gradients();
  const Tensor slot = gradient_slots_.at(depth);
  const Tensor loss_slot = TensorOver(loss_slots_.buffer, depth, {1});
  const int mid = ShardTreeSplit(node.lo, node.hi);
  SumShards(windows, missing, {node.lo, mid}, depth + 1);
  rt.queue().Copy(grads.buffer, 0, slot.buffer, 0, grads.numel() * sizeof(float));
  rt.queue().Copy(loss_.buffer, 0, loss_slot.buffer, depth * sizeof(float), sizeof(float));
  SumShards(windows, missing, {mid, node.hi}, depth + 1);
  Add(rt, grads, slot, grads);  // right + left: a + b has the bits of b + a
  Add(rt, loss_, loss_slot, loss_);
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

// Several ranks: this rank's tree nodes on its device, copied to the host and gathered on
// rank 0, which sums them in the tree's order (SumShardTree) and broadcasts gradients, loss
// and the stop flags (one stopping rank stops all at the same step). Not MPI_Allreduce (but for
// two ranks of one node each): its order of additions depends on the number of ranks and the
// message size.
bool TrainingRun::SumOverRanks(const std::vector<WindowRef>& windows, int missing) {
  const cl::Runtime& rt = *rt_;
  const Tensor grads = model_->flat_gradients();
  const size_t count = static_cast<size_t>(grads.numel()), width = count + 1;
  const size_t bytes = count * sizeof(float);
  for (size_t i = 0; i < my_nodes_.size(); ++i) {
    SumShards(windows, missing, my_nodes_[i], 0);
    rt.Finish();  // this rank's backward
    const auto copying = Clock::now();
    rt.queue().Read(grads.buffer, 0, bytes, send_.data() + i * width);
    rt.queue().Read(loss_.buffer, 0, sizeof(float), send_.data() + i * width + count);
    copy_seconds_ += SecondsSince(copying);
  }
  send_.back() = g_stop_requested ? 1.0f : 0.0f;  // read once, as in one process
  const auto waiting = Clock::now();
  group_.Barrier();  // for the figures only: the wait for the slower rank, not the exchange
  const auto summing = Clock::now();
  if (pairwise_) {
    // Two ranks of one tree node each: the tree's last addition is a + b for every element,
    // which MPI_Allreduce computes exactly (one addition of two operands, commutative), with
    // less traffic through rank 0 than a gather and a broadcast.
    group_.Sum(send_.data(), send_.size());
    std::copy(send_.begin(), send_.end(), summed_.begin());
  } else {
    FixedOrderSum(width);
  }
  const auto summed = Clock::now();
  rt.queue().Write(grads.buffer, 0, bytes, summed_.data());
  rt.queue().Write(loss_.buffer, 0, sizeof(float), summed_.data() + count);
  allreduce_seconds_ += std::chrono::duration<double>(summed - summing).count();
  wait_seconds_ += std::chrono::duration<double>(summing - waiting).count();
  copy_seconds_ += SecondsSince(summed);
  return summed_.back() > 0;
}

// Rank 0 gathers every rank's node sums and stop flag, adds the nodes in the shard tree's order
// and broadcasts the sum and whether some rank stops.
void TrainingRun::FixedOrderSum(size_t width) {
  group_.Gather(send_.data(), send_counts_, gathered_.data());
  if (lead_) {
    std::vector<const float*> nodes;
    float stop = 0;
    size_t offset = 0;
    for (int r = 0; r < group_.size(); ++r) {
      for (size_t i = 0; i < node_counts_[r]; ++i) nodes.push_back(&gathered_[offset + i * width]);
      offset += send_counts_[r];
      stop = std::max(stop, gathered_[offset - 1]);
    }
    SumShardTree(total_shards_, group_.size(), nodes, width, summed_.data());
    summed_.back() = stop;
  }
  group_.Broadcast(summed_.data(), summed_.size());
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
  char row[256];
  std::snprintf(row, sizeof row, "%lld,%.6f,%.6f,%.4f,%.6e,%.4f,%.1f,%.1f",
                static_cast<long long>(step_), mean_loss, validation_loss_, validation_position_,
                lr_, grad_norm, samples_per_second, elapsed_before_ + SecondsSince(start_));
  if (lead_) log_ << row << "\n" << std::flush;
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
  ResumeFile resume;
  resume.step = step_;
  std::ostringstream rng_text;
  rng_text << rng_;
  const WindowSampler::Position position = sampler_->position();
  resume.state = {{"config", ModelConfigJson(config_)},
                  {"feature_layout", layout_json_},
                  {"rng", rng_text.str()},
                  {"sampler_epoch", position.epoch},
                  {"sampler_index", position.index},
                  {"max_missing", o_.data_options.max_missing},
                  {"mirror", mirror_},
                  {"gap_draw", GapDrawName(gap_draw_)},
                  {"dropout", dropout_},
                  {"seed", o_.seed},
                  {"adam_step", optimiser_->step()},
                  {"validation_loss", validation_loss_},
                  {"validation_position_error", validation_position_},
                  {"elapsed_seconds", elapsed_before_ + SecondsSince(start_)}};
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
  const size_t device_bytes = arena_->reserved_bytes() + parameter_bytes * 4 +  // values, grads,
                              parameter_bytes * gradient_slots_.size();         // m, v; the slots
  Say("done: " + std::to_string(step_ - first_step_) + " steps in " +
      Duration(SecondsSince(start_)) + "; model " + o_.out + ", peak device memory " +
      std::to_string(device_bytes >> 20) + " MiB");
  if (!group_.distributed() || step_ == first_step_) return;
  const double per_step = 1000.0 / double(step_ - first_step_);
  char text[200];
  std::snprintf(text, sizeof text,
                "%d ranks: all-reduce %.2f ms/step, waiting for the slower rank %.2f ms/step, "
                "gradient copies device<->host %.2f ms/step",
                group_.size(), allreduce_seconds_ * per_step, wait_seconds_ * per_step,
                copy_seconds_ * per_step);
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
