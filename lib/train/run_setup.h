#pragma once

// What a training run trains on, set up from its options before the device is touched
// (docs/training.md, "How to train", "Mirroring", "Fine-tuning for keys and a root path"): the
// options checked, the BVH files loaded into a corpus (retargeted onto one skeleton), the takes
// split into training and validation takes (the training takes also mirrored when the run
// mirrors), their windows, the model's sizes, the normalisation statistics of a new run, and
// what the model files record of it all. Bad input fails here with one line, on every rank
// alike.

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "lib/model/model_file.h"
#include "lib/model/silk_model.h"
#include "lib/train/corpus.h"
#include "lib/train/distributed.h"
#include "lib/train/reconcile.h"
#include "lib/train/resume_state.h"
#include "lib/train/run_checkpoint.h"
#include "lib/train/trainer.h"
#include "lib/windows/layout.h"

namespace silk {

// Throws silk::Error naming the option for a value out of its range or options that do not go
// together.
void CheckTrainOptions(const TrainOptions& options);

// Animator control (--extra-keys, --known-root): known frames or a root path in some gaps.
inline bool TrainsAnimatorControl(const TrainOptions& options) {
  return options.extra_keys > 0 || options.known_root > 0;
}

struct RunData {
  std::vector<std::string> files;  // the BVH files, in order
  CorpusLoadStats load_stats;
  TrainingCorpus corpus;
  TakeSplit split;      // with mirroring, split.train lists the mirrored takes after the others
  bool mirror = false;  // the training takes are also used mirrored
  int window_length = 0;
  std::vector<WindowRef> train_windows, validation_windows;
  int joints = 0;
  ModelConfig config;  // the options' sizes (or the --init-from model's) with d_in/d_out set
  // The options' data options with known_mask on for animator control (--extra-keys,
  // --known-root) or when the --init-from model has it.
  DataOptions data_options;
};

// The run's data. `init` is the --init-from model (else null): files of other rigs are
// retargeted onto its skeleton, else (with several ranks) onto the first file's, and the run
// takes its sizes. `resumed` is the --resume checkpoint's state (else null): it decides
// mirroring when --mirror is auto. With several ranks, each first fills the feature cache for
// its share of the files.
RunData LoadRunData(const TrainOptions& options, const ProcessGroup& group, const ModelFile* init,
                    const ResumeState* resumed, const SayLine& say);

// The model files' record of the run: its skeleton and feature layout, and as training options
// the options and data figures, the gap draw and dropout (as reconciled), the animator control
// probabilities, where an --init-from run started and the validation takes. The batch and shard
// size the trainer adds.
ModelRecord ModelRecordOf(const TrainOptions& options, const RunData& data, GapDraw gap_draw,
                          double dropout, const ModelFile* init);

// A new run's statistics of its training windows, rounded to the float32 that the model and
// resume files hold, so that a resumed run (and inference) normalises with the same numbers.
Normalisation FreshNormalisation(const RunData& data);

// Rank 0's normalisation statistics on every rank (computed once, from the same windows).
void BroadcastNormalisation(const ProcessGroup& group, Normalisation* norm);

}  // namespace silk
