#include "lib/train/gradient_sum.h"

#include <algorithm>
#include <chrono>

#include "lib/compute/elementwise.h"

namespace silk {

namespace {

using Clock = std::chrono::steady_clock;
double SecondsBetween(Clock::time_point from, Clock::time_point to) {
  return std::chrono::duration<double>(to - from).count();
}

}  // namespace

ShardGradientSum::ShardGradientSum(const cl::Runtime& rt, const SilkModel& model,
                                   const Tensor& loss, const ProcessGroup& group,
                                   int shards_per_rank)
    : rt_(rt),
      model_(model),
      group_(group),
      loss_(loss),
      shards_per_rank_(shards_per_rank),
      total_shards_(shards_per_rank * group.size()) {
  // One partial sum per level below the largest node this rank sums on its device.
  const int depth = ShardTreeDepth(shards_per_rank_);
  for (int i = 0; i < depth; ++i)
    gradient_slots_.push_back(MakeTensor(rt_, {model_.parameter_count()}));
  loss_slots_ = MakeTensor(rt_, {std::max(depth, 1)});

  if (!group_.distributed()) return;
  // Several ranks: each sends the sums of its nodes of the shard tree (gradients and loss) and
  // its stop flag to rank 0, which adds them in the tree's order and broadcasts the result.
  for (int r = 0; r < group_.size(); ++r) {
    const std::vector<ShardRange> nodes =
        ShardTreeNodesIn(total_shards_, r * shards_per_rank_, (r + 1) * shards_per_rank_);
    if (r == group_.rank()) my_nodes_ = nodes;
    node_counts_.push_back(nodes.size());
    send_counts_.push_back(nodes.size() * (model_.parameter_count() + 1) + 1);
  }
  pairwise_ = group_.size() == 2 && node_counts_[0] == 1 && node_counts_[1] == 1;
  send_.resize(send_counts_[group_.rank()]);
  if (group_.rank() == 0) {
    size_t total = 0;
    for (size_t count : send_counts_) total += count;
    gathered_.resize(total);
  }
  summed_.resize(model_.parameter_count() + 2);  // gradients, loss, stop flag
}

bool ShardGradientSum::Sum(const RunShard& run_shard, const std::atomic<bool>& stop_requested) {
  if (group_.distributed()) return SumOverRanks(run_shard, stop_requested);
  SumOnDevice(run_shard, {0, total_shards_}, 0);
  return stop_requested;
}

// The gradients and loss of the shards of `node`, summed as the shard tree does, into the
// model's gradient buffer and loss_. The left half's sum waits in slot `depth` while the right
// half runs (every backward overwrites the gradient buffer).
void ShardGradientSum::SumOnDevice(const RunShard& run_shard, ShardRange node, int depth) {
  if (node.hi - node.lo == 1) {
    run_shard(node.lo);
    return;
  }
  const Tensor grads = model_.flat_gradients();
  const Tensor slot = gradient_slots_.at(depth);
  const Tensor loss_slot = TensorOver(loss_slots_.buffer, depth, {1});
  const int mid = ShardTreeSplit(node.lo, node.hi);
  SumOnDevice(run_shard, {node.lo, mid}, depth + 1);
  rt_.queue().Copy(grads.buffer, 0, slot.buffer, 0, grads.numel() * sizeof(float));
  rt_.queue().Copy(loss_.buffer, 0, loss_slot.buffer, depth * sizeof(float), sizeof(float));
  SumOnDevice(run_shard, {mid, node.hi}, depth + 1);
  Add(rt_, grads, slot, grads);  // right + left: a + b has the bits of b + a
  Add(rt_, loss_, loss_slot, loss_);
}

// Several ranks: this rank's tree nodes on its device, copied to the host and gathered on
// rank 0, which sums them in the tree's order (SumShardTree) and broadcasts gradients, loss
// and the stop flags. Not MPI_Allreduce (but for two ranks of one node each): its order of
// additions depends on the number of ranks and the message size.
bool ShardGradientSum::SumOverRanks(const RunShard& run_shard,
                                    const std::atomic<bool>& stop_requested) {
  const Tensor grads = model_.flat_gradients();
  const size_t count = static_cast<size_t>(grads.numel()), width = count + 1;
  const size_t bytes = count * sizeof(float);
  for (size_t i = 0; i < my_nodes_.size(); ++i) {
    SumOnDevice(run_shard, my_nodes_[i], 0);
    rt_.Finish();  // this rank's backward
    const auto copying = Clock::now();
    rt_.queue().Read(grads.buffer, 0, bytes, send_.data() + i * width);
    rt_.queue().Read(loss_.buffer, 0, sizeof(float), send_.data() + i * width + count);
    copy_seconds_ += SecondsBetween(copying, Clock::now());
  }
  send_.back() = stop_requested ? 1.0f : 0.0f;  // read once, as in one process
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
  rt_.queue().Write(grads.buffer, 0, bytes, summed_.data());
  rt_.queue().Write(loss_.buffer, 0, sizeof(float), summed_.data() + count);
  exchange_seconds_ += SecondsBetween(summing, summed);
  wait_seconds_ += SecondsBetween(waiting, summing);
  copy_seconds_ += SecondsBetween(summed, Clock::now());
  return summed_.back() > 0;
}

// Rank 0 gathers every rank's node sums and stop flag, adds the nodes in the shard tree's order
// and broadcasts the sum and whether some rank stops.
void ShardGradientSum::FixedOrderSum(size_t width) {
  group_.Gather(send_.data(), send_counts_, gathered_.data());
  if (group_.rank() == 0) {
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

}  // namespace silk
