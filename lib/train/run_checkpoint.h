#pragma once

// A training run's checkpoint of one step (docs/training.md, "Files next to the model `M`"): the
// model file of the weights and statistics with what the run records about itself, and the resume
// file of the trainer's state and the AdamW moments, saved as a pair (SaveCheckpoint,
// lib/train/checkpoint.h); with --keep-checkpoints the model file is also kept under the step's
// name.

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>

#include "lib/compute/device.h"
#include "lib/compute/optimizer.h"
#include "lib/model/silk_model.h"
#include "lib/train/distributed.h"
#include "lib/train/reconcile.h"
#include "lib/train/resume_state.h"
#include "lib/windows/layout.h"

namespace silk {

// What a run's model files hold besides the weights and statistics (MakeModelFile,
// lib/model/model_io.h).
struct ModelRecord {
  nlohmann::json skeleton;          // SkeletonJson of the corpus
  nlohmann::json feature_layout;    // FeatureLayoutJson of the run
  nlohmann::json training_options;  // the options and data of the run
};

// The checkpoint of step `step` at `model_path`: the model file of `model` and `norm`, the
// resume file of `state` (its adam_step set here from `optimiser`) and `optimiser`'s moments;
// with `keep`, the model file also as KeptCheckpointPathOf(model_path, step).
void WriteTrainingCheckpoint(const std::string& model_path, int64_t step, const SilkModel& model,
                             const Normalisation& norm, const ModelRecord& record,
                             const AdamW& optimiser, ResumeState state, bool keep);

// Every rank adds the same sums in the same order, so the weights stay identical; each
// checkpoint confirms it (by a hash of the weights) and, should they ever differ, says so and
// carries on with rank 0's weights and moments on every rank. One process: nothing to confirm.
void ConfirmIdenticalWeights(const ProcessGroup& group, const cl::Runtime& rt,
                             const SilkModel& model, AdamW& optimiser, int64_t step,
                             const SayLine& say);

}  // namespace silk
