#include "lib/compute/elementwise.h"

#include <string>

namespace silk {

void RequireContiguous(const Tensor& t, const char* op, const char* name) {
  if (t.empty()) throw Error(std::string(op) + ": " + name + " has no buffer");
  if (!t.contiguous()) {
    throw Error(std::string(op) + ": " + name + " " + t.ShapeString() + " is not contiguous");
  }
}

void RequireSameSize(const Tensor& a, const Tensor& b, const char* op) {
  if (a.numel() != b.numel()) {
    throw Error(std::string(op) + ": sizes differ: " + a.ShapeString() + " vs " + b.ShapeString());
  }
}

void RequireShape(const Tensor& t, const Shape& shape, const char* op, const char* name) {
  if (t.shape_vector() != shape) {
    Tensor expected;
    expected.rank = static_cast<int>(shape.size());
    for (size_t i = 0; i < shape.size() && i < kMaxTensorDims; ++i) expected.shape[i] = shape[i];
    throw Error(std::string(op) + ": " + name + " is " + t.ShapeString() + ", expected " +
                expected.ShapeString());
  }
}

void Fill(const cl::Runtime& rt, const Tensor& t, float value) {
  RequireContiguous(t, "Fill", "t");
  cl::Kernel k = rt.GetKernel("elementwise.cl", "fill");
  const int n = static_cast<int>(t.numel());
  k.SetArgs(t.buffer, t.offset_arg(), n, value);
  rt.Launch1D(k, n);
}

void Add(const cl::Runtime& rt, const Tensor& a, const Tensor& b, const Tensor& out) {
  RequireContiguous(a, "Add", "a");
  RequireContiguous(b, "Add", "b");
  RequireContiguous(out, "Add", "out");
  RequireSameSize(a, b, "Add");
  RequireSameSize(a, out, "Add");
  cl::Kernel k = rt.GetKernel("elementwise.cl", "add");
  const int n = static_cast<int>(a.numel());
  k.SetArgs(a.buffer, a.offset_arg(), b.buffer, b.offset_arg(), out.buffer, out.offset_arg(), n);
  rt.Launch1D(k, n);
}

void Scale(const cl::Runtime& rt, const Tensor& x, float alpha, const Tensor& out) {
  RequireContiguous(x, "Scale", "x");
  RequireContiguous(out, "Scale", "out");
  RequireSameSize(x, out, "Scale");
  cl::Kernel k = rt.GetKernel("elementwise.cl", "scale");
  const int n = static_cast<int>(x.numel());
  k.SetArgs(x.buffer, x.offset_arg(), out.buffer, out.offset_arg(), n, alpha);
  rt.Launch1D(k, n);
}

void Accumulate(const cl::Runtime& rt, const Tensor& dst, const Tensor& src, float alpha) {
  RequireContiguous(dst, "Accumulate", "dst");
  RequireContiguous(src, "Accumulate", "src");
  RequireSameSize(dst, src, "Accumulate");
  cl::Kernel k = rt.GetKernel("elementwise.cl", "accumulate");
  const int n = static_cast<int>(dst.numel());
  k.SetArgs(dst.buffer, dst.offset_arg(), src.buffer, src.offset_arg(), n, alpha);
  rt.Launch1D(k, n);
}

}  // namespace silk
