#include "lib/train/run_setup.h"

#include <algorithm>
#include <memory>
#include <optional>
#include <utility>

#include "dataio/mirror.h"
#include "lib/compute/dropout.h"
#include "lib/model/model_io.h"
#include "lib/train/validation.h"
#include "lib/util/error.h"

namespace silk {
namespace {

// A mirrored copy of every training take, after them in the corpus and in split.train (so the
// windows of the unmirrored takes keep their indices).
void AddMirroredTakes(const MirrorMap& map, RunData* data) {
  TrainingCorpus& corpus = data->corpus;
  const std::vector<int> originals = data->split.train;
  for (int t : originals) {
    Take mirrored = corpus.takes[t];
    mirrored.name += " (mirrored)";
    std::vector<double> row(mirrored.poses.cols());
    for (Eigen::Index f = 0; f < mirrored.poses.rows(); ++f) {
      MirrorPose(map, corpus.rig, corpus.takes[t].poses.row(f).data(), row.data());
      // Rounded to float32 as the cached poses are, so every run sees the same numbers.
      for (size_t k = 0; k < row.size(); ++k)
        mirrored.poses(f, static_cast<Eigen::Index>(k)) = static_cast<float>(row[k]);
    }
    data->split.train.push_back(static_cast<int>(corpus.takes.size()));
    corpus.takes.push_back(std::move(mirrored));
  }
}

}  // namespace

void CheckTrainOptions(const TrainOptions& o) {
  CheckDataOptions(o.data_options);
  if (o.batch < 1) throw Error("--batch must be at least 1");
  if (o.shard < 1) throw Error("--shard must be at least 1");
  if (o.steps < 1) throw Error("--steps must be at least 1");
  for (auto [name, value] : {std::pair<const char*, int64_t>{"--warmup", o.warmup},
                             {"--checkpoint-every", o.checkpoint_every},
                             {"--log-every", o.log_every},
                             {"--validate-every", o.validate_every}})
    if (value < 1)
      throw Error(std::string(name) + " must be at least 1, not " + std::to_string(value));
  if (o.validation_windows < 0) throw Error("--validation-windows must not be negative");
  if (o.dropout) RequireDropoutOption(*o.dropout);
  if (o.lr_cooldown < 0 || o.lr_cooldown > o.steps)
    throw Error("--lr-cooldown must be 0..--steps (" + std::to_string(o.steps) + "), not " +
                std::to_string(o.lr_cooldown));
  for (auto [name, value] : {std::pair<const char*, double>{"--extra-keys", o.extra_keys},
                             {"--known-root", o.known_root}})
    if (!(value >= 0.0 && value <= 1.0))
      throw Error(std::string(name) + " is a probability: 0..1, not " + std::to_string(value));
  if (TrainsAnimatorControl(o) && o.data_options.fill != MissingFill::kZeros)
    throw Error("--extra-keys / --known-root need --fill zeros");
  if (!o.init_from.empty() && o.resume)
    throw Error(
        "--init-from starts a new run: it cannot go with --resume (the checkpoint has "
        "the weights)");
}

RunData LoadRunData(const TrainOptions& o, const ProcessGroup& group, const ModelFile* init,
                    const ResumeState* resumed, const SayLine& say) {
  RunData data;
  data.data_options = o.data_options;
  if (TrainsAnimatorControl(o)) data.data_options.known_mask = true;
  data.files = SelectBvhFiles(o.data, o.subjects);
  // Files of other rigs are retargeted onto the fine-tuned model's skeleton, else onto the first
  // file's (which every MPI rank must take the same, whatever its share of the files).
  std::unique_ptr<TrainingSkeleton> onto;
  if (init) {
    onto = std::make_unique<TrainingSkeleton>();
    onto->skeleton = ModelSkeletonOf(*init, o.init_from);
    onto->rig = ModelFeatureRigOf(*init, o.init_from);
    onto->fps = ModelFramesPerSecond(*init);
    onto->profile = ModelRigProfile(*init, o.init_from);
  } else if (group.distributed()) {
    onto = std::make_unique<TrainingSkeleton>(TrainingSkeletonOfFile(data.files.front()));
  }
  const std::string cache = CachePathOf(o.out);
  if (group.distributed()) {
    // Each rank first fills the feature cache for its share of the files (entries are written
    // atomically), so that every file is parsed once, in parallel; then all load from the cache.
    std::vector<std::string> share;
    for (size_t i = group.rank(); i < data.files.size(); i += group.size())
      share.push_back(data.files[i]);
    if (!share.empty()) LoadTrainingCorpus(share, cache, o.data_options, nullptr, onto.get());
    group.Agree("");
  }
  data.corpus = LoadTrainingCorpus(data.files, cache, o.data_options, &data.load_stats, onto.get());
  data.split = SplitTakes(data.corpus, o.validation_takes);
  if (const std::optional<MirrorMap> map =
          MirrorMapOfRun(o.mirror, resumed, data.corpus.skeleton, data.corpus.rig, say)) {
    data.mirror = true;
    AddMirroredTakes(*map, &data);
  }
  const int offset = o.data_options.window_offset;
  data.window_length = WindowLengthFor(o.data_options.max_missing);
  data.train_windows = MakeWindows(data.corpus, data.split.train, offset, data.window_length);
  if (data.train_windows.empty())
    throw Error("no training windows: every training take is shorter than " +
                std::to_string(data.window_length) + " frames");
  data.validation_windows = PickValidationWindows(
      MakeWindows(data.corpus, data.split.validation, offset, data.window_length),
      o.validation_windows);

  data.joints = data.corpus.skeleton.joint_count();
  data.config = o.sizes;
  if (init)
    AdoptInitFromSizes(*init, o.init_from, data.corpus.skeleton, data.corpus.rig, &data.config,
                       &data.data_options);
  data.config.d_in = InputFeatureCount(data.joints, data.data_options);
  data.config.d_out = OutputFeatureCount(data.joints, data.data_options);
  data.config.keypos = data.data_options.keyframe_position;
  data.config.Validate();
  return data;
}

ModelRecord ModelRecordOf(const TrainOptions& o, const RunData& data, GapDraw gap_draw,
                          double dropout, const ModelFile* init) {
  ModelRecord record;
  nlohmann::json& options = record.training_options;
  options = {{"batch", o.batch},
             {"steps", o.steps},
             {"warmup", o.warmup},
             {"lr_factor", o.lr_factor},
             {"seed", o.seed},
             {"window_offset", o.data_options.window_offset},
             {"max_missing", o.data_options.max_missing},
             {"subjects", FormatSubjectList(o.subjects)},
             {"files", data.files.size()},
             {"train_windows", data.train_windows.size()},
             {"validation_windows", data.validation_windows.size()}};
  if (data.mirror) options["mirror"] = true;
  if (o.lr_cooldown > 0) options["lr_cooldown"] = o.lr_cooldown;
  options["gap_draw"] = GapDrawName(gap_draw);
  if (dropout > 0) options["dropout"] = dropout;
  if (TrainsAnimatorControl(o)) {
    options["extra_keys"] = o.extra_keys;
    options["known_root"] = o.known_root;
  }
  if (init) RecordInitFrom(*init, o.init_from, &options);
  nlohmann::json validation_names = nlohmann::json::array();
  for (int t : data.split.validation) validation_names.push_back(data.corpus.takes[t].name);
  options["validation_takes"] = validation_names;
  record.skeleton = SkeletonJson(data.corpus.skeleton);
  record.feature_layout =
      FeatureLayoutJson(data.corpus.skeleton, data.corpus.rig, data.data_options);
  return record;
}

Normalisation FreshNormalisation(const RunData& data) {
  Normalisation norm = ComputeNormalisation(data.corpus, data.train_windows, data.data_options);
  for (std::vector<double>* v :
       {&norm.input_mean, &norm.input_std, &norm.output_mean, &norm.output_std})
    for (double& x : *v) x = static_cast<float>(x);
  return norm;
}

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

}  // namespace silk
