#include "lib/compute/activation.h"

#include "lib/compute/elementwise.h"

namespace silk {

namespace {

void CheckElementwise(const char* op, const Tensor& x, const Tensor& other, const char* name) {
  RequireContiguous(x, op, "x");
  RequireContiguous(other, op, name);
  RequireSameSize(x, other, op);
}

void CheckParam(const char* op, const Tensor& a, const char* name) {
  RequireContiguous(a, op, name);
  if (a.numel() != 1) {
    throw Error(std::string(op) + ": " + name + " must have one element, not " + a.ShapeString());
  }
}

}  // namespace

void ReluForward(const cl::Runtime& rt, const Tensor& x, const Tensor& y) {
  CheckElementwise("ReluForward", x, y, "y");
  cl::Kernel k = rt.GetKernel("activation.cl", "relu_forward");
  const int n = static_cast<int>(x.numel());
  k.SetArgs(x.buffer, x.offset_arg(), y.buffer, y.offset_arg(), n);
  rt.Launch1D(k, n);
}

void ReluBackward(const cl::Runtime& rt, const Tensor& x, const Tensor& dy, const Tensor& dx,
                  bool accumulate) {
  CheckElementwise("ReluBackward", x, dy, "dy");
  CheckElementwise("ReluBackward", x, dx, "dx");
  cl::Kernel k = rt.GetKernel("activation.cl", "relu_backward");
  const int n = static_cast<int>(x.numel());
  k.SetArgs(x.buffer, x.offset_arg(), dy.buffer, dy.offset_arg(), dx.buffer, dx.offset_arg(), n,
            static_cast<int>(accumulate));
  rt.Launch1D(k, n);
}

void PreluForward(const cl::Runtime& rt, const Tensor& x, const Tensor& a, const Tensor& y) {
  CheckElementwise("PreluForward", x, y, "y");
  CheckParam("PreluForward", a, "a");
  cl::Kernel k = rt.GetKernel("activation.cl", "prelu_forward");
  const int n = static_cast<int>(x.numel());
  k.SetArgs(x.buffer, x.offset_arg(), a.buffer, a.offset_arg(), y.buffer, y.offset_arg(), n);
  rt.Launch1D(k, n);
}

void PreluBackward(const cl::Runtime& rt, const Tensor& x, const Tensor& a, const Tensor& dy,
                   const Tensor* dx, const Tensor& da, bool accumulate) {
  CheckElementwise("PreluBackward", x, dy, "dy");
  CheckParam("PreluBackward", a, "a");
  CheckParam("PreluBackward", da, "da");
  const int n = static_cast<int>(x.numel());
  if (dx) {
    CheckElementwise("PreluBackward", x, *dx, "dx");
    cl::Kernel k = rt.GetKernel("activation.cl", "prelu_backward_input");
    k.SetArgs(x.buffer, x.offset_arg(), a.buffer, a.offset_arg(), dy.buffer, dy.offset_arg(),
              dx->buffer, dx->offset_arg(), n, static_cast<int>(accumulate));
    rt.Launch1D(k, n);
  }
  cl::Kernel k = rt.GetKernel("activation.cl", "prelu_backward_param");
  const size_t local = rt.ReductionLocalSize(k, 256);
  k.SetArgs(x.buffer, x.offset_arg(), dy.buffer, dy.offset_arg(), da.buffer, da.offset_arg(), n,
            static_cast<int>(accumulate), cl::LocalBytes{local * sizeof(float)});
  rt.LaunchGroups(k, 1, local);
}

}  // namespace silk
