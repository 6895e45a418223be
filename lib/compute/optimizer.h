#pragma once

// AdamW as torch.optim.AdamW (decoupled weight decay, bias correction), with global
// gradient-norm clipping as torch.nn.utils.clip_grad_norm_, and the Noam learning-rate schedule.

#include <cstdint>
#include <string>
#include <vector>

#include "lib/compute/device.h"
#include "lib/compute/tensor.h"

namespace silk {

// lr(s) = factor * d_model^-0.5 * min(s^-0.5, s * warmup^-1.5), a pure function; s = 0 gives 0.
// The training loop passes s = the number of the update about to be made (1 for the first).
// (TST's form base * min(...) is factor = base * sqrt(d_model).)
double NoamLearningRate(double factor, int d_model, int64_t step, int64_t warmup);

// --lr-cooldown: the factor on the rate of update `step` of a run of `steps` whose last
// `cooldown` updates fall linearly towards zero: 1 before them, then (steps - step + 1) /
// cooldown, so the first of them has the full rate and the last 1/cooldown of it (a
// warm-up-stable-decay schedule's decay). cooldown 0: 1 everywhere (the design's schedule).
double CooldownFactor(int64_t step, int64_t steps, int64_t cooldown);

struct AdamWOptions {
  float beta1 = 0.9f;
  float beta2 = 0.999f;
  float eps = 1e-8f;
  float weight_decay = 0.01f;  // applied only to parameters registered with decay = true
  float max_grad_norm = 1.0f;  // global L2 clip over all gradients; <= 0 disables clipping
};

class AdamW {
 public:
  // One parameter tensor and its gradient (same number of elements, both contiguous).
  // decay: weight matrices true; biases, LayerNorm gains/biases and PReLU slopes false.
  struct Parameter {
    Tensor value;
    Tensor grad;
    bool decay = false;
  };

  // Allocates the moments (zero) for `parameters`. Parameters whose values share one buffer
  // and whose gradients share one buffer are updated by a single launch (a flat parameter
  // buffer is one launch in all); otherwise one launch per tensor.
  AdamW(const cl::Runtime& rt, std::vector<Parameter> parameters, AdamWOptions options = {});

  // One update with learning rate `lr`: the gradient norm is reduced on the device and the
  // clip factor min(1, max_norm / (norm + 1e-6)) is applied inside the update kernel (no host
  // read). Gradients are read, not modified. Increments step().
  void Step(float lr);

  // sqrt(sum of squares of all gradients) of the last Step (reduced whether clipping is on or
  // not); reads one float back from the device (for logging).
  float LastGradientNorm() const;

  int64_t step() const { return step_; }
  const AdamWOptions& options() const { return options_; }
  int64_t parameter_count() const { return total_; }
  // Update launches per Step: one per distinct (value buffer, gradient buffer) pair.
  int update_launches() const { return static_cast<int>(groups_.size()); }

  // Optimiser state for resume files: the first and second moments, flat in the order of the
  // parameters given to the constructor, and the step count.
  void SaveState(std::vector<float>* m, std::vector<float>* v) const;
  void LoadState(const std::vector<float>& m, const std::vector<float>& v, int64_t step);

 private:
  struct Group {  // parameters sharing a value buffer and a gradient buffer
    cl::Buffer values, grads;
    uint32_t segments = 0;
    uint32_t total = 0;         // elements
    uint32_t state_offset = 0;  // first element of this group in m_ / v_
    cl::Buffer starts, value_offsets, grad_offsets, decays;
  };

  const cl::Runtime* rt_;
  AdamWOptions options_;
  struct StateRange {  // where one constructor parameter's moments are in m_ / v_
    int64_t start, count;
  };

  std::vector<Group> groups_;
  std::vector<StateRange> state_ranges_;
  int64_t total_ = 0;
  int64_t step_ = 0;
  cl::Buffer m_, v_;
  cl::Buffer partials_;  // kSumSquaresGroups per group
  cl::Buffer sum_squares_;
  size_t chunk_;         // elements per adamw_step item (by device type)
  std::string defines_;  // the kernels' #defines (SUMSQ_GROUP, ADAMW_CHUNK)
};

}  // namespace silk
