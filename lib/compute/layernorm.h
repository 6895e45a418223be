#pragma once

// LayerNorm over the last dimension with gain and bias, as torch.nn.LayerNorm(d) (eps 1e-5,
// biased variance). x, y (rows, d) (any leading shape), gain, bias (d). The forward saves each
// row's mean and 1/sqrt(var + eps) in mean, rstd (rows) for the backward. API as in linear.h.
// `layout` (lib/compute/row_layout.h): kAuto = one work-item per row on CPU devices, one work-group
// per row on GPUs; tests force either.

#include "lib/compute/device.h"
#include "lib/compute/row_layout.h"
#include "lib/compute/tensor.h"

namespace silk {

// The one definition of LayerNorm's epsilon; the kernels get it as LAYERNORM_EPS (the program
// prelude, lib/compute/program_cache.cpp).
constexpr float kLayerNormEps = 1e-5f;

void LayerNormForward(const cl::Runtime& rt, const Tensor& x, const Tensor& gain,
                      const Tensor& bias, const Tensor& y, const Tensor& mean, const Tensor& rstd,
                      RowLayout layout = RowLayout::kAuto);

// The residual stream step of a pre-LN Transformer layer in one pass (see docs/performance.md,
// "Fused kernels"): h = h + lin_bias + residual in place, where h holds x W^T of the Linear before
// it (LinearNoBiasForward) and residual (rows, d) may be null; then y = LayerNorm(h) with mean and
// rstd saved, exactly as LayerNormForward(h, ...) in the same layout. The backward needs no kernel
// of its own: LayerNormBackward on h with accumulate = true into the residual's gradient, and the
// Linear's LinearBackward (its ColumnSum is lin_bias's gradient).
void BiasResidualLayerNormForward(const cl::Runtime& rt, const Tensor& h, const Tensor& lin_bias,
                                  const Tensor* residual, const Tensor& gain, const Tensor& bias,
                                  const Tensor& y, const Tensor& mean, const Tensor& rstd,
                                  RowLayout layout = RowLayout::kAuto);

void LayerNormBackward(const cl::Runtime& rt, const Tensor& x, const Tensor& gain,
                       const Tensor& mean, const Tensor& rstd, const Tensor& dy, const Tensor* dx,
                       const Tensor& dgain, const Tensor& dbias, bool accumulate = false,
                       RowLayout layout = RowLayout::kAuto);

}  // namespace silk
