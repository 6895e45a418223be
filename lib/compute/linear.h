#pragma once

// Linear layer with bias, as torch.nn.Linear: y = x W^T + b with x (N, in), W (out, in),
// b (out), y (N, out). x may be any tensor whose last dimension is `in` (it is taken as
// (rows, in)); all tensors contiguous.
//
// Layer API (the same for every layer in lib/): free functions over tensors the caller owns
// (parameters from MakeTensor, activations from an Arena). Forward writes its outputs; Backward
// takes the forward's inputs (and saved statistics) plus dy and writes dx and the parameter
// gradients; with accumulate = true it adds into them instead (gradient of a value used twice,
// or of a residual stream). A null dx skips the input gradient.

#include "lib/compute/device.h"
#include "lib/compute/tensor.h"

namespace silk {

void LinearForward(const cl::Runtime& rt, const Tensor& x, const Tensor& weight, const Tensor& bias,
                   const Tensor& y);

void LinearBackward(const cl::Runtime& rt, const Tensor& x, const Tensor& weight, const Tensor& dy,
                    const Tensor* dx, const Tensor& dweight, const Tensor& dbias,
                    bool accumulate = false);

// y = x W^T without the bias: the GEMM of a Linear whose bias a fused kernel adds afterwards
// (LinearReluForward, BiasResidualLayerNormForward in layernorm.h).
void LinearNoBiasForward(const cl::Runtime& rt, const Tensor& x, const Tensor& weight,
                         const Tensor& y);

// Linear followed by ReLU, y = max(x W^T + b, 0), the bias and the ReLU in one pass over y (the
// pre-activation is not kept: y > 0 is the same mask).
void LinearReluForward(const cl::Runtime& rt, const Tensor& x, const Tensor& weight,
                       const Tensor& bias, const Tensor& y);

// Backward of LinearReluForward given its output y: d_pre (rows, out) receives dy masked by y > 0
// (d_pre may alias dy), summed into dbias in the same pass; then dx and dweight as LinearBackward.
void LinearReluBackward(const cl::Runtime& rt, const Tensor& x, const Tensor& weight,
                        const Tensor& y, const Tensor& dy, const Tensor& d_pre, const Tensor* dx,
                        const Tensor& dweight, const Tensor& dbias, bool accumulate = false);

// The kernels of LinearForward/Backward, also useful on their own:
// y (rows, cols) += b (cols) on every row.
void AddBias(const cl::Runtime& rt, const Tensor& y, const Tensor& bias);
// db (cols) (+)= the sum over rows of dy (rows, cols).
void ColumnSum(const cl::Runtime& rt, const Tensor& dy, const Tensor& db, bool accumulate = false);

}  // namespace silk
