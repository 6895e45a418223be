#pragma once

// Activations, element-wise on contiguous tensors of any shape. API as in linear.h.

#include "lib/compute/device.h"
#include "lib/compute/tensor.h"

namespace silk {

// y = max(x, 0). y may alias x.
void ReluForward(const cl::Runtime& rt, const Tensor& x, const Tensor& y);
// dx = dy where x > 0, else 0 (x: the forward's input).
void ReluBackward(const cl::Runtime& rt, const Tensor& x, const Tensor& dy, const Tensor& dx,
                  bool accumulate = false);

// PReLU with one shared parameter `a` (a tensor of shape (1)), as torch.nn.PReLU():
// y = x for x >= 0, a * x otherwise.
void PreluForward(const cl::Runtime& rt, const Tensor& x, const Tensor& a, const Tensor& y);
// dx = dy * (x >= 0 ? 1 : a); da (shape (1)) = sum over x < 0 of dy * x.
void PreluBackward(const cl::Runtime& rt, const Tensor& x, const Tensor& a, const Tensor& dy,
                   const Tensor* dx, const Tensor& da, bool accumulate = false);

}  // namespace silk
