#pragma once

// Dropout (docs/training.md, "Dropout"): in training, each element of a sublayer's output is
// kept with probability 1 - p and scaled by 1 / (1 - p), or set to zero. Which elements are kept
// is a pure function of (key, element index), not a stored mask: the backward recomputes it,
// the same step gives the same mask whatever the number of shards or ranks (the index counts
// rows of the whole step's batch, not of one shard), and a resumed run repeats its steps bit for
// bit. The keep test is written twice, here for the host (tests, references) and in
// cl_kernels/dropout.cl; tests/cl_dropout_test.cpp holds them equal.

#include <cstdint>

#include "lib/compute/device.h"
#include "lib/compute/tensor.h"

namespace silk {

// splitmix64's finaliser: a bijection of 64-bit words whose outputs pass as independent
// uniform draws for consecutive inputs.
constexpr uint64_t MixBits(uint64_t z) {
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// The probabilities dropout takes: 0 <= p < 1 (NaN is none of them).
constexpr bool IsDropoutProbability(double p) { return p >= 0 && p < 1; }
// Throws silk::Error "--dropout is a probability: 0 <= p < 1, not P" for any other value (the
// option's one check, for silk train and silk bench).
void RequireDropoutOption(double p);

// The drop threshold for probability p in [0, 1): element kept when its 32-bit draw is at least
// this, so it is kept with probability 1 - threshold / 2^32.
uint32_t DropoutThreshold(double p);

// Whether element `index` (row * cols + col over the step's whole batch) is kept under `key`.
constexpr bool DropoutKeeps(uint64_t key, uint64_t index, uint32_t threshold) {
  return static_cast<uint32_t>(MixBits(key + (index + 1) * 0x9E3779B97F4A7C15ull) >> 32) >=
         threshold;
}

// One draw of dropout masks: the probability, the key of the draw (e.g. of a training step)
// and the row of the step's batch where this forward's rows begin. Each site of the model
// (layer, sublayer) draws with its own key, SiteKey(site).
struct DropoutDraw {
  double probability = 0;
  uint64_t key = 0;
  int64_t first_row = 0;

  bool active() const { return probability > 0; }
  uint64_t SiteKey(uint64_t site) const { return MixBits(key ^ MixBits(site + 1)); }
};

// The key of training step `step` of a run seeded `seed`.
constexpr uint64_t DropoutStepKey(uint64_t seed, int64_t step) {
  return MixBits(MixBits(seed) + static_cast<uint64_t>(step));
}

// x (rows, cols) contiguous, bias (cols), in place: x = keep ? (x + bias) / (1 - p) : 0, the
// keep test of element (first_row + r) * cols + c under site_key.
void BiasDropoutForward(const cl::Runtime& rt, const Tensor& x, const Tensor& bias,
                        const DropoutDraw& draw, uint64_t site_key);
// The backward of the dropout alone: dx = keep ? dy / (1 - p) : 0 (dx may alias dy), same mask.
void DropoutBackward(const cl::Runtime& rt, const Tensor& dy, const Tensor& dx,
                     const DropoutDraw& draw, uint64_t site_key);

}  // namespace silk
