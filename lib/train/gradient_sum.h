#pragma once

// A training step's gradient and loss, summed over the step's gradient shards in the fixed order
// of the shard tree (lib/train/shards.h), so that the bits do not depend on how many ranks
// computed them: this rank's tree nodes on its device (the left half of a node waits in a slot
// while the right half runs), then, with several ranks, the nodes of every rank up the rest of
// the tree on rank 0, whose sum every rank gets back. docs/training.md, "Gradient shards".

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <vector>

#include "lib/compute/device.h"
#include "lib/compute/tensor.h"
#include "lib/model/silk_model.h"
#include "lib/train/distributed.h"
#include "lib/train/shards.h"

namespace silk {

class ShardGradientSum {
 public:
  // Forward and backward of global shard `shard` (of the step's shards_per_rank x ranks): its
  // gradient into the model's gradient buffer (overwritten) and its loss into `loss`.
  using RunShard = std::function<void(int shard)>;

  // The device's partial-sum slots for `shards_per_rank` shards a rank and, with several ranks,
  // the host buffers of the exchange. `loss` is one float on the device, the model's and `group`
  // outlive this.
  ShardGradientSum(const cl::Runtime& rt, const SilkModel& model, const Tensor& loss,
                   const ProcessGroup& group, int shards_per_rank);

  // The step's sum into the model's gradient buffer and `loss`. Returns whether some rank was
  // asked to stop: `stop_requested` is read once, after this rank's shards (a signal that comes
  // later is seen after the next step), and one stopping rank stops all at the same step.
  bool Sum(const RunShard& run_shard, const std::atomic<bool>& stop_requested);

  // Gradient-sized slots on the device (parameter_count floats each).
  size_t gradient_slots() const { return gradient_slots_.size(); }
  // Several ranks: seconds spent adding over the ranks, waiting for the slower rank, and copying
  // gradients between the device and the host.
  double exchange_seconds() const { return exchange_seconds_; }
  double wait_seconds() const { return wait_seconds_; }
  double copy_seconds() const { return copy_seconds_; }

 private:
  void SumOnDevice(const RunShard& run_shard, ShardRange node, int depth);
  bool SumOverRanks(const RunShard& run_shard, const std::atomic<bool>& stop_requested);
  void FixedOrderSum(size_t width);

  const cl::Runtime& rt_;
  const SilkModel& model_;
  const ProcessGroup& group_;
  Tensor loss_, loss_slots_;
  std::vector<Tensor> gradient_slots_;
  int shards_per_rank_ = 0, total_shards_ = 0;

  // Several ranks: this rank's tree nodes, the floats each rank sends, the exchange buffers.
  std::vector<ShardRange> my_nodes_;
  std::vector<size_t> node_counts_, send_counts_;
  std::vector<float> send_, gathered_, summed_;
  bool pairwise_ = false;  // 2 ranks, one node each: MPI_Allreduce is exact
  double exchange_seconds_ = 0, wait_seconds_ = 0, copy_seconds_ = 0;
};

}  // namespace silk
