#pragma once

// How a run's options meet what it starts from (docs/training.md, "Resume", "Fine-tuning for
// keys and a root path").
//
// A checkpoint (--resume): each setting it records (mirror, gap draw, dropout, --max-missing)
// is the option as given, else the checkpoint's, with one line when the two differ; the sizes
// and feature layout must be the run's.
//
// A model file (--init-from): the run takes its sizes, its known-mask switch, its weights and
// statistics (the known-mask input columns it lacks start at zero, so step 0 computes the
// file's function), and AdamW's moments from MODEL.resume when that lies next to it at the same
// step; the feature layout (but the mask) and skeleton must be the run's.

#include <cstdint>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "dataio/mirror.h"
#include "lib/model/model_file.h"
#include "lib/model/silk_model.h"
#include "lib/train/corpus.h"
#include "lib/train/resume_state.h"

namespace silk {

// Where a line for the user goes (the trainer's progress output).
using SayLine = std::function<void(const std::string&)>;

// ---- --resume (`resumed` null for a new run) ----

// --gap-draw as given; without it a new run draws inverse (measured to help, docs/training.md
// "Measured decisions") and a resumed one as its checkpoint did (a checkpoint without the key
// drew uniformly).
GapDraw GapDrawOfRun(const std::optional<GapDraw>& option, const ResumeState* resumed,
                     const SayLine& say);
// --dropout as given, else 0 for a new run and the checkpoint's for a resumed one (one from
// before the option had none).
double DropoutOfRun(const std::optional<double>& option, const ResumeState* resumed,
                    const SayLine& say);
// The rig's left/right pairing when the run trains on mirrored takes: --mirror on / off as
// given; auto: a resumed run as its checkpoint was (an asymmetric rig is then an error, as with
// on), a new one when the rig is left/right symmetric (else one line saying why not).
std::optional<MirrorMap> MirrorMapOfRun(MirrorMode mode, const ResumeState* resumed,
                                        const Skeleton& skeleton, const FeatureRig& rig,
                                        const SayLine& say);
// Throws silk::Error naming `resume_path` unless the checkpoint's sizes and feature layout are
// the run's.
void CheckCheckpointFitsRun(const ResumeState& resumed, const nlohmann::json& config,
                            const nlohmann::json& feature_layout, const std::string& resume_path);
// Where a resumed run's data order goes on: the checkpoint's position, or the start of its next
// epoch (with one line) when the windows are others: mirrored or not unlike the checkpoint, or
// another --max-missing (then windows of `window_length` frames).
WindowSampler::Position ResumedSamplerPosition(const ResumeState& resumed, bool mirror,
                                               int max_missing, int window_length,
                                               const SayLine& say);
// A resumed fine-tune goes on recording where it started (--init-from is not repeated): the
// init_from keys of the checkpoint's training options into `training_options`.
void CarryInitFrom(const nlohmann::json& checkpoint_options, nlohmann::json* training_options);

// ---- --init-from MODEL (`init` read from `init_path`) ----

// The file's sizes into `config` and its known-mask switch into `data_options`; throws
// silk::Error naming the file when its feature layout (but the mask) or skeleton is not the
// run's.
void AdoptInitFromSizes(const ModelFile& init, const std::string& init_path,
                        const Skeleton& skeleton, const FeatureRig& rig, ModelConfig* config,
                        DataOptions* data_options);
// Where the run started, for the model file's training options: the file's name (the path is
// the training machine's and means nothing elsewhere), its SHA-256 and its step.
void RecordInitFrom(const ModelFile& init, const std::string& init_path,
                    nlohmann::json* training_options);
// The file's input columns (its inp.weight's width).
int64_t InitFromInputColumns(const ModelFile& init);
// The file's weights (not its norm.* statistics), inp.weight widened to config.d_in columns with
// zeros.
std::map<std::string, HostTensor> InitFromWeights(const ModelFile& init,
                                                  const std::string& init_path,
                                                  const ModelConfig& config);
struct AdamMoments {
  std::vector<float> m, v;
  int64_t step = 0;
};
// The run's AdamW moments (`moment_count` floats each, in the order of model.parameters())
// when MODEL.resume lies next to the file at the same step, the new columns' moments at zero:
// the fine-tune then continues that optimiser instead of a fresh one, whose first
// bias-corrected steps move every weight by about lr. nullopt without MODEL.resume, or with one
// line when it is at another step.
std::optional<AdamMoments> InitFromMoments(const ModelFile& init, const std::string& init_path,
                                           const SilkModel& model, int64_t moment_count,
                                           const SayLine& say);
// The file's statistics, extended for the known-mask columns; throws silk::Error naming the
// file when they do not have `d_in` inputs.
Normalisation InitFromNormalisation(const ModelFile& init, const std::string& init_path, int joints,
                                    const DataOptions& data_options, int d_in);

}  // namespace silk
