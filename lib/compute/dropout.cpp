#include "lib/compute/dropout.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "lib/compute/elementwise.h"
#include "lib/util/error.h"
#include "lib/util/text.h"

namespace silk {

namespace {

void RequireProbability(double p, const char* op) {
  if (!IsDropoutProbability(p))
    throw Error(std::string(op) + ": dropout probability " + ShortNumber(p) + " is not in [0, 1)");
}

// The kernels' trailing arguments: n, cols, key, first row, threshold, scale.
void SetMaskArgs(cl::Kernel& k, cl_uint first, const Tensor& t, const DropoutDraw& draw,
                 uint64_t site_key, const char* op) {
  RequireProbability(draw.probability, op);
  if (draw.first_row < 0) throw Error(std::string(op) + ": negative first row");
  k.SetArg(first, static_cast<int>(t.numel()));
  k.SetArg(first + 1, static_cast<int>(t.cols()));
  k.SetArg(first + 2, static_cast<cl_ulong>(site_key));
  k.SetArg(first + 3, static_cast<cl_long>(draw.first_row));
  k.SetArg(first + 4, static_cast<cl_uint>(DropoutThreshold(draw.probability)));
  k.SetArg(first + 5, static_cast<float>(1.0 / (1.0 - draw.probability)));
}

}  // namespace

void RequireDropoutOption(double p) {
  if (!IsDropoutProbability(p))
    throw Error("--dropout is a probability: 0 <= p < 1, not " + ShortNumber(p));
}

uint32_t DropoutThreshold(double p) {
  RequireProbability(p, "DropoutThreshold");
  return static_cast<uint32_t>(std::min<long long>(std::llround(std::ldexp(p, 32)), 0xFFFFFFFFll));
}

void BiasDropoutForward(const cl::Runtime& rt, const Tensor& x, const Tensor& bias,
                        const DropoutDraw& draw, uint64_t site_key) {
  const char* op = "BiasDropoutForward";
  RequireContiguous(x, op, "x");
  RequireContiguous(bias, op, "bias");
  if (bias.numel() != x.cols())
    throw Error(std::string(op) + ": bias " + bias.ShapeString() + " does not match x " +
                x.ShapeString());
  cl::Kernel k = rt.GetKernel("dropout.cl", "bias_dropout_forward");
  k.SetArgs(x.buffer, x.offset_arg(), bias.buffer, bias.offset_arg());
  SetMaskArgs(k, 4, x, draw, site_key, op);
  rt.Launch1D(k, static_cast<int>(x.numel()));
}

void DropoutBackward(const cl::Runtime& rt, const Tensor& dy, const Tensor& dx,
                     const DropoutDraw& draw, uint64_t site_key) {
  const char* op = "DropoutBackward";
  RequireContiguous(dy, op, "dy");
  RequireContiguous(dx, op, "dx");
  RequireSameSize(dy, dx, op);
  cl::Kernel k = rt.GetKernel("dropout.cl", "dropout_backward");
  k.SetArgs(dy.buffer, dy.offset_arg(), dx.buffer, dx.offset_arg());
  SetMaskArgs(k, 4, dy, draw, site_key, op);
  rt.Launch1D(k, static_cast<int>(dy.numel()));
}

}  // namespace silk
