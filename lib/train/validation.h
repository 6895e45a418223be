#pragma once

// A training run's validation (docs/training.md, "The log"): at most --validation-windows
// windows of the held-out takes, evenly spaced over them, in fixed batches of one gradient shard
// at gap lengths 5, 15 and 30 (those up to --max-missing; the same whatever the number of
// ranks), scored by the L1 loss and the position error of the missing frames, each the mean
// over the batches.

#include <vector>

#include "lib/train/corpus.h"
#include "lib/train/shard_pass.h"
#include "lib/windows/layout.h"

namespace silk {

// At most `count` of `windows`, evenly spaced over them.
std::vector<WindowRef> PickValidationWindows(const std::vector<WindowRef>& windows, int count);

// Mean Euclidean error (file units, cm for LaFAN1) of the world joint positions of the missing
// frames, from normalised predicted and true poses.
double MissingFramePositionError(const std::vector<float>& predicted, const Batch& batch,
                                 const Normalisation& norm, int joints);

struct ValidationScore {
  double loss = -1;            // L1 loss of the normalised features
  double position_error = -1;  // MissingFramePositionError
};

class ValidationSet {
 public:
  ValidationSet() = default;
  // The batches of `shard` windows each (the windows past the last whole shard are left out).
  ValidationSet(const TrainingCorpus& corpus, const std::vector<WindowRef>& windows, int shard,
                const Normalisation& norm, const DataOptions& data_options, int joints);

  // No batch: no windows, or fewer than one shard.
  bool empty() const { return batches_.empty(); }

  // Every batch through `pass` (no backward, no dropout). Not for an empty set.
  ValidationScore Score(const cl::Runtime& rt, ShardPass& pass) const;

 private:
  std::vector<Batch> batches_;
  Normalisation norm_;
  int joints_ = 0;
};

}  // namespace silk
