#pragma once

// Multi-head self-attention with the learned relative-position table of TST / SILK
// (../shared/bench/torch_reference.py, RelPos and Layer.forward between qkv and the output
// projection). The qkv and output Linear layers are ordinary Linear layers outside this file.
//
//   R(p)       = l2(PReLU(l1(p))),  p = -(T-1)..T-1, a (2T-1, d_head) table, row c <-> p = c-(T-1)
//   logit(i,j) = (q_i . k_j + q_i . R(j - i)) / sqrt(d_head)     (per head, no mask)
//   out_i      = sum_j softmax_j(logit(i, .)) v_j                 (heads concatenated)
//
// The table is computed once per forward and shared by every head and layer; each layer's
// backward ADDS its share into the one d_table, whose gradient then flows once through the MLP.
// See docs/attention.md.

#include <string>
#include <vector>

#include "lib/compute/device.h"
#include "lib/compute/row_layout.h"
#include "lib/compute/tensor.h"

namespace silk {

// The relative-position MLP: l1 = Linear(1, d_head), one shared PReLU slope, l2 =
// Linear(d_head, d_head), all with biases. Parameters and gradients get buffers of their own
// at construction; the members are public so a model may rebind them to views of its flat
// parameter / gradient buffers (same shapes).
class RelativePositionTable {
 public:
  RelativePositionTable(const cl::Runtime& rt, int d_head);

  int d_head() const { return d_head_; }

  // The parameters (w) and their gradients (g), one struct used twice. torch names under the
  // module ("rel."): l1.weight (d_head, 1), l1.bias (d_head), act.weight (1), l2.weight
  // (d_head, d_head), l2.bias (d_head).
  struct Weights {
    Tensor l1_weight, l1_bias, prelu_weight, l2_weight, l2_bias;
  };
  Weights w, g;

  // {name, value, gradient} of the five tensors in the order above; names without the prefix.
  struct NamedParameter {
    std::string name;
    Tensor value, grad;
    bool is_matrix;  // gets weight decay (l1.weight and l2.weight)
  };
  std::vector<NamedParameter> Parameters() const;

  // torch's defaults: Linear weights and biases U(-1/sqrt(fan_in), 1/sqrt(fan_in)), PReLU 0.25.
  // Deterministic for a given seed.
  void Initialize(uint64_t seed);

  // The table for `length` frames, (2T-1, d_head), allocated in `arena` together with the
  // activations Backward needs (valid until the arena is rewound past them). Also returns,
  // in *d_table when non-null, a zeroed (2T-1, d_head) tensor from `arena` for every layer's
  // attention backward to accumulate into.
  Tensor Forward(Arena& arena, int length, Tensor* d_table = nullptr);

  // Given the d_table of the last Forward, summed over all layers, writes the five parameter
  // gradients (with accumulate = true adds into them instead), as the layers of linear.h.
  void Backward(Arena& arena, const Tensor& d_table, bool accumulate = false);

 private:
  const cl::Runtime* rt_;
  int d_head_;
  int length_ = 0;
  Tensor pre_, hidden_;  // l1 output and PReLU output of the last Forward
};

// How RelativeAttention computes: kProducts, batched GEMMs per head around the softmax kernels
// (heads copied out of qkv and back); kFused, one item per window and head that does the whole
// attention in cache (cl_kernels/attention_cpu.cl; d_head a multiple of 16 up to kMaxFusedHead, T up to
// kMaxFusedLength); kAuto, kFused where it applies on the `cpu` GEMM backend (CPU devices),
// else kProducts.
enum class AttentionPath { kAuto, kProducts, kFused };

// The attention op of one layer between its qkv Linear and its output projection. Holds the
// tensors the backward needs from its last Forward (in the arena; on the fused path also the
// qkv given to Forward, which must keep its values until Backward).
class RelativeAttention {
 public:
  static constexpr int kMaxFusedLength = 64;
  static constexpr int kMaxFusedHead = 128;  // d_head, a multiple of 16

  RelativeAttention(const cl::Runtime& rt, int num_heads);

  // qkv: (batch*T, 3d) contiguous, columns [q | k | v], each head's d_head columns contiguous
  // (torch's view(b, t, 3, h, dh)); table: (2T-1, d_head). Returns (batch*T, d), the heads
  // concatenated (column h*d_head + e), allocated in `arena`. d = 3d/3 must divide by heads.
  Tensor Forward(Arena& arena, const Tensor& qkv, const Tensor& table, int batch);

  // Given d_out (batch*T, d): returns d_qkv (batch*T, 3d) from `arena` (overwritten, not
  // accumulated) and ADDS the table gradient into d_table (2T-1, d_head).
  Tensor Backward(Arena& arena, const Tensor& d_out, const Tensor& d_table);

  // The softmax probabilities of the last Forward, (batch*heads*T, T); row (b*H + h)*T + i.
  const Tensor& probabilities() const { return probs_; }

  // The softmax kernels' layout (lib/compute/row_layout.h); kAuto (the default) follows the device.
  void set_row_layout(RowLayout layout) { row_layout_ = layout; }
  void set_path(AttentionPath path) { path_ = path; }
  // Whether the last Forward took the fused path.
  bool fused() const { return fused_; }

 private:
  const cl::Runtime* rt_;
  int num_heads_;
  int batch_ = 0, length_ = 0, d_head_ = 0;
  Tensor heads_;  // (3, batch*heads, T, d_head): q, k, v split by head
  Tensor probs_;  // (batch*heads*T, T)
  Tensor table_;  // the table the last Forward used
  Tensor qkv_;    // the fused path's input (its backward reads q, k, v there)
  RowLayout row_layout_ = RowLayout::kAuto;
  AttentionPath path_ = AttentionPath::kAuto;
  bool fused_ = false;

  Tensor FusedForward(Arena& arena, const Tensor& qkv, int batch);
  Tensor FusedBackward(Arena& arena, const Tensor& d_out, const Tensor& d_table);
};

}  // namespace silk
