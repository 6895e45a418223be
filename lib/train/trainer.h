#pragma once

// `silk train`: folders of BVH files to a trained SILK model (../shared/spec/silk-design.md
// section 1, "Training"). Files next to the model M: M.resume (weights + AdamW moments + data
// order + RNG, for --resume), M.log.csv (every logged step), M.cache/ (features per BVH file).
// Checkpoints (model and resume file) are written atomically every `checkpoint_every` steps,
// at the end, and on SIGINT/SIGTERM; a kill -9 leaves the last checkpoint loadable.
//
// Under an MPI launcher (`mpirun -np N silk train`, silk built with Open MPI; docs/training.md)
// the N processes train one model data-parallel: each drives one device (SelectDeviceForRank by
// local rank), draws the same global batch of N x `batch` windows and trains on its slice; the
// gradients are summed over the ranks before every step, so all hold the same weights. The sum
// is over gradient shards in a fixed order (lib/train/shards.h), so N ranks of `batch` and one
// process of N x `batch` train bit-identical weights (same shard size, device and backend). Rank 0
// alone prints, logs, validates and checkpoints; a stop on any rank stops all at one step.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "dataio/mirror.h"
#include "lib/model/silk_model.h"
#include "lib/train/checkpoint.h"
#include "lib/train/corpus.h"

namespace silk {

struct TrainOptions {
  std::vector<std::string> data;                             // folders (or files) of BVH
  std::vector<int> subjects;                                 // empty = every file
  std::optional<std::vector<std::string>> validation_takes;  // nullopt = the default
  DataOptions data_options;
  ModelConfig sizes;  // preset name and sizes; d_in/d_out are set from the data
  int batch = 64;     // windows per step (per rank: a step of N ranks trains on N x batch)
  // Gradient shards (lib/train/shards.h): a rank's batch is computed in shards of the largest
  // divisor of `batch` up to this many windows, whose gradients are summed in a fixed order, so
  // that 1 x 64 and 2 x 32 (any N with the same shard size) give the same weights bit for bit.
  int shard = 32;
  int64_t steps = 1000;  // total steps of the run (a resumed run continues up to it)
  int64_t warmup = 1000;
  double lr_factor = 0.5;
  // --lr-cooldown: the last this many steps of `steps` scale the Noam rate linearly down towards
  // zero (CooldownFactor, lib/compute/optimizer.h); 0, the default, is the design's schedule.
  int64_t lr_cooldown = 0;
  uint64_t seed = 1;
  std::string out = "model.safetensors";
  std::string device;  // SelectDeviceForRank: several ranks may list one device each, a,b,...
  int64_t checkpoint_every = 500;
  int64_t log_every = 25;
  int64_t validate_every = 250;
  int validation_windows = 128;  // at most this many held-out windows are scored
  bool resume = false;
  // --keep-checkpoints: every checkpoint's model file is also kept as KeptCheckpointPathOf(out,
  // step) (lib/train/checkpoint.h), e.g. for silk average; resume files are not kept.
  bool keep_checkpoints = false;
  bool quiet = false;  // no progress line (tests)
  // Animator control (docs/training.md "Fine-tuning for keys and a root path"): the
  // probability per window of 1-3 known frames inside the gap, and of a known root path. Either
  // above 0 turns data_options.known_mask on.
  double extra_keys = 0;
  double known_root = 0;
  // --mirror (docs/training.md "Mirroring"): every training take is also used mirrored
  // left/right (dataio/mirror.h); the validation takes are not. kAuto, the default because it
  // measurably lowers the validation error: on when the rig is left/right symmetric, else off
  // with a line on stderr; a resumed run keeps its checkpoint's setting.
  MirrorMode mirror = MirrorMode::kAuto;
  // --gap-draw: how each step draws its gap length (lib/train/corpus.h). nullopt: a new run
  // draws inverse (it measurably helps at short gaps; uniform is the design's), a resumed one
  // as its checkpoint did.
  std::optional<GapDraw> gap_draw;
  // --dropout P (docs/training.md, "Dropout"): each sublayer's output is dropped with
  // probability P in training (lib/compute/dropout.h; validation and fill never drop).
  // nullopt: 0 (the design's) for a new run, the checkpoint's for a resumed one.
  std::optional<double> dropout;
  // --init-from MODEL: start from that model file's weights, normalisation, sizes and step
  // (the learning-rate schedule goes on from it; fresh AdamW moments). Input columns the file
  // lacks (the known-mask ones) start with zero weights, so step 0 computes the file's function.
  std::string init_from;
};

struct TrainResult {
  int64_t step = 0;             // the last step made
  double last_loss = 0;         // mean training loss of the last log interval
  double last_validation = -1;  // validation L1 of the last validation (-1: none)
  bool interrupted = false;     // stopped by SIGINT/SIGTERM after writing a checkpoint
};

// Throws silk::Error for bad input; with several ranks, set-up errors are reported by the lowest
// failing rank and the other ranks throw OtherRankFailed (lib/train/distributed.h).
TrainResult Train(const TrainOptions& options);

// The paths next to the model.
std::string LogPathOf(const std::string& model_path);
std::string CachePathOf(const std::string& model_path);

}  // namespace silk
