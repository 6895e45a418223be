#pragma once

// GEMMs on row-major tensors, by one of two backends (CLBlast, or silk's CPU kernels; see
// ResolveGemmBackend below). Each operand is a 2-D tensor (or 3-D for the batched form)
// whose last stride is 1; its row stride (strides[rank-2]) is the leading dimension, so a
// column Slice of a wider matrix works without a copy. CLBlast errors throw silk::Error naming
// the routine, the status and the shapes. The first call on a device applies the tuned CLBlast
// parameters for it (lib/compute/clblast_tuning.h, EnsureClblastTuning).

#include "lib/compute/device.h"
#include "lib/compute/tensor.h"

namespace silk {

enum class Transpose { kNo, kYes };

// c = alpha * op(a) * op(b) + beta * c, with op(a) (m, k), op(b) (k, n), c (m, n).
// beta == 0 overwrites c (its old contents may be anything, even NaN).
void Gemm(const cl::Runtime& rt, Transpose transpose_a, Transpose transpose_b, float alpha,
          const Tensor& a, const Tensor& b, float beta, const Tensor& c);

// The same for every index of dimension 0 of 3-D tensors (batch, rows, cols), whose batch
// strides (strides[0]) may be anything, e.g. heads laid out (batch*heads, T, d_head).
void GemmBatched(const cl::Runtime& rt, Transpose transpose_a, Transpose transpose_b, float alpha,
                 const Tensor& a, const Tensor& b, float beta, const Tensor& c);

// y (rows, n) = x (rows, k) W^T for a weight W (n, k) of a Linear layer: Gemm(kNo, kYes, 1, x,
// W, 0, y). While rt.weights_frozen() the CPU backend packs W into its panel layout once (on the
// first call, kept in rt.packed_weights()) and reuses it: inference skips a pack per product.
// With `bias` (n), the CPU backend also adds it to every row as it stores y, then ReLU when
// `relu`, and returns true; otherwise (no bias, or the clblast backend) it returns false and
// the caller adds the bias.
bool GemmWeights(const cl::Runtime& rt, const Tensor& x, const Tensor& weight, const Tensor& y,
                 const Tensor* bias = nullptr, bool relu = false);

// dW (out, in) = dy^T x + beta dW (dy (rows, out), x (rows, in)): the weight gradient of a
// Linear layer, Gemm(kYes, kNo, 1, dy, x, beta, dW). With `dbias` (out), the CPU backend also
// writes the column sums of dy to it (adds them when beta is 1) as it packs dy^T, and returns
// true; otherwise (no dbias, the clblast backend, or a dy it reads in place) it returns false
// and the caller sums the columns.
bool GemmWeightGradient(const cl::Runtime& rt, const Tensor& dy, const Tensor& x, float beta,
                        const Tensor& dweight, const Tensor* dbias = nullptr);

// The same for a Linear followed by a ReLU with output y: d_pre = dy where y > 0, dW = d_pre^T x
// + beta dW, db (+)= the column sums of d_pre, with d_pre written (dy, y, d_pre contiguous, one
// shape; d_pre may be dy). The CPU backend masks, sums and writes d_pre as it packs and returns
// true; where it cannot (the clblast backend, a narrow x), nothing is launched and it returns
// false.
bool GemmReluWeightGradient(const cl::Runtime& rt, const Tensor& dy, const Tensor& y,
                            const Tensor& d_pre, const Tensor& x, float beta, const Tensor& dweight,
                            const Tensor& dbias);

}  // namespace silk
