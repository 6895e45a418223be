#pragma once

// One gradient shard of windows through the model on the device, forward and, in training,
// backward, in memory planned once (docs/runtime.md, "Memory plan"): the buffers of the largest
// shard's inputs and targets and the loss, and an arena that has held the largest shard's pass
// (with dropout, whose backward holds one more tensor) and may then not grow, so that the loop
// allocates no device memory.

#include <cstddef>
#include <optional>

#include "lib/compute/device.h"
#include "lib/compute/dropout.h"
#include "lib/compute/tensor.h"
#include "lib/model/silk_model.h"
#include "lib/train/corpus.h"

namespace silk {

class ShardPass {
 public:
  // The buffers of a shard of `shard` windows of up to `max_frames` feature frames, and of the
  // loss (one float). The runtime and the model outlive this.
  ShardPass(const cl::Runtime& rt, SilkModel& model, int shard, int max_frames);

  // The memory plan: the largest shard once, forward and backward with dropout `dropout` (the
  // run's), then the arena must not grow.
  void Plan(double dropout);

  // `batch` (of `shard` windows) into the input and target buffers.
  void Upload(const Batch& batch);

  // The shard of `frames`-frame windows in the buffers through the model; the loss into loss().
  // The loss is the mean over the rows of `loss_windows` windows: the global batch in training,
  // so that the shards' gradients sum to the gradient of the whole batch. With `backward` the
  // model's gradients are the shard's. Returns the model's output.
  Tensor Run(int frames, bool backward, int loss_windows, const DropoutDraw& dropout = {});

  const Tensor& loss() const { return loss_; }
  size_t arena_bytes() const { return arena_->reserved_bytes(); }

 private:
  const cl::Runtime& rt_;
  SilkModel& model_;
  const int shard_, max_frames_;
  Tensor inputs_, targets_, loss_;
  std::optional<Arena> arena_;
};

}  // namespace silk
