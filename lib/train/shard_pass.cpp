#include "lib/train/shard_pass.h"

#include "lib/compute/elementwise.h"
#include "lib/compute/loss.h"

namespace silk {

ShardPass::ShardPass(const cl::Runtime& rt, SilkModel& model, int shard, int max_frames)
    : rt_(rt), model_(model), shard_(shard), max_frames_(max_frames) {
  const ModelConfig& config = model.config();
  inputs_ = MakeTensor(rt, {int64_t{shard} * max_frames, config.d_in});
  targets_ = MakeTensor(rt, {int64_t{shard} * max_frames, config.d_out});
  loss_ = MakeTensor(rt, {1});
}

void ShardPass::Plan(double dropout) {
  arena_.emplace(rt_);
  Zero(rt_, inputs_);
  Zero(rt_, targets_);
  Run(max_frames_, true, shard_, DropoutDraw{dropout, 0, 0});
  arena_->set_growth_allowed(false);
  rt_.Finish();
}

void ShardPass::Upload(const Batch& batch) {
  const ModelConfig& config = model_.config();
  const int64_t rows = int64_t{batch.batch} * batch.frames;
  silk::Upload(rt_, TensorOver(inputs_.buffer, 0, {rows, config.d_in}), batch.inputs);
  silk::Upload(rt_, TensorOver(targets_.buffer, 0, {rows, config.d_out}), batch.outputs);
}

Tensor ShardPass::Run(int frames, bool backward, int loss_windows, const DropoutDraw& dropout) {
  const ModelConfig& config = model_.config();
  const int64_t rows = int64_t{shard_} * frames;
  Tensor x = TensorOver(inputs_.buffer, 0, {rows, config.d_in});
  Tensor target = TensorOver(targets_.buffer, 0, {rows, config.d_out});
  arena_->Reset();
  Tensor y = model_.Forward(*arena_, x, shard_, frames, dropout);
  const float n = float(int64_t{loss_windows} * frames * config.d_out);
  L1LossForward(rt_, y, target, nullptr, n, loss_);
  if (backward) {
    Tensor dy = arena_->Alloc({rows, config.d_out});
    L1LossBackward(rt_, y, target, nullptr, n, dy);
    model_.Backward(*arena_, dy);
  }
  return y;
}

}  // namespace silk
