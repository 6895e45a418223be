#pragma once

// Element-wise ops on contiguous tensors (cl_kernels/elementwise.cl). Shapes must have the same
// number of elements; outputs may alias inputs.

#include "lib/compute/device.h"
#include "lib/compute/tensor.h"

namespace silk {

// Every element of t = value.
void Fill(const cl::Runtime& rt, const Tensor& t, float value);
inline void Zero(const cl::Runtime& rt, const Tensor& t) { Fill(rt, t, 0.0f); }
// out = a + b (e.g. a residual: Add(rt, h, branch, h)).
void Add(const cl::Runtime& rt, const Tensor& a, const Tensor& b, const Tensor& out);
// out = alpha * x.
void Scale(const cl::Runtime& rt, const Tensor& x, float alpha, const Tensor& out);
// dst += alpha * src (gradient accumulation).
void Accumulate(const cl::Runtime& rt, const Tensor& dst, const Tensor& src, float alpha = 1.0f);

// Throws silk::Error "<op>: <name> <shape> is not contiguous" unless t is contiguous.
void RequireContiguous(const Tensor& t, const char* op, const char* name);
// Throws silk::Error unless a and b have the same number of elements.
void RequireSameSize(const Tensor& a, const Tensor& b, const char* op);
// Throws silk::Error unless t has exactly `shape`.
void RequireShape(const Tensor& t, const Shape& shape, const char* op, const char* name);

}  // namespace silk
