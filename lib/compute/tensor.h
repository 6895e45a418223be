#pragma once

// ggml-style tensors: one struct with shape, strides, buffer and offset, float32 on the device.
// Row-major: the last dimension is the contiguous one. A view (Reshape, Slice, Select) shares the
// buffer of the tensor it is taken from; nothing is copied. All kernels in silk take a tensor's
// (buffer, offset) and, unless documented otherwise, need contiguous tensors (checked).
//
// Memory plan: parameters and their gradients get their own buffers (MakeTensor); every
// activation, gradient and scratch tensor of a step comes from an Arena, which hands out
// sub-ranges of a few big buffers. Reset() rewinds it, so the next step's identical sequence
// of Alloc calls gets the same memory: after the first step nothing is allocated.

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "lib/compute/cl_runtime.h"
#include "lib/compute/device.h"

namespace silk {

using Shape = std::vector<int64_t>;
constexpr int kMaxTensorDims = 4;

struct Tensor {
  cl::Buffer buffer;
  int64_t offset = 0;  // in elements (floats) from the start of buffer
  int rank = 0;
  std::array<int64_t, kMaxTensorDims> shape{};    // shape[0 .. rank-1]
  std::array<int64_t, kMaxTensorDims> strides{};  // in elements

  // dim(-1) is the last dimension.
  int64_t dim(int i) const { return shape[i < 0 ? rank + i : i]; }
  int64_t numel() const;
  int64_t cols() const { return rank ? shape[rank - 1] : 1; }  // the last dimension
  int64_t rows() const;                                        // product of all others
  bool contiguous() const;
  bool empty() const { return !buffer; }
  Shape shape_vector() const { return Shape(shape.begin(), shape.begin() + rank); }
  std::string ShapeString() const;  // "(41, 13)"
  // The offset as a kernel argument; throws if the addressed range does not fit an int.
  int offset_arg() const;

  // Views. Reshape needs a contiguous tensor and the same number of elements; one dimension
  // may be -1 (inferred).
  Tensor Reshape(const Shape& new_shape) const;
  // Elements start .. start+length-1 of dimension `d` (a view with the same strides).
  Tensor Slice(int d, int64_t start, int64_t length) const;
  // Index `index` of dimension `d`; the result has one dimension fewer.
  Tensor Select(int d, int64_t index) const;
};

// A contiguous row-major tensor of `shape` (1 to 4 dims, each >= 1) over an existing buffer.
Tensor TensorOver(const cl::Buffer& buffer, int64_t offset, const Shape& shape);
// A contiguous tensor with a buffer of its own (for parameters and their gradients). Its
// contents are undefined: Fill or Upload it.
Tensor MakeTensor(const cl::Runtime& rt, const Shape& shape);

// Blocking copies between host floats and a tensor (any strides; contiguous ones are one
// transfer). `host.size()` must equal numel().
void Upload(const cl::Runtime& rt, const Tensor& t, const std::vector<float>& host);
std::vector<float> Download(const cl::Runtime& rt, const Tensor& t);
// dst = src, element by element (same shape, both contiguous).
void CopyTensor(const cl::Runtime& rt, const Tensor& src, const Tensor& dst);

// Bump allocator over device buffers ("chunks"). Tensors it hands out are contiguous and
// 256-byte aligned, valid until Reset()/Rewind() past them. Not thread-safe.
class Arena {
 public:
  struct Mark {
    size_t chunk = 0;
    size_t offset_bytes = 0;
  };

  explicit Arena(const cl::Runtime& rt, size_t chunk_bytes = size_t{64} << 20);

  Tensor Alloc(const Shape& shape);
  // Rewinds to empty; the buffers are kept for the next pass.
  void Reset() { position_ = Mark{}; }
  // Scoped scratch: Mark m = arena.mark(); ...Alloc...; arena.Rewind(m);
  Mark mark() const { return position_; }
  void Rewind(const Mark& m) { position_ = m; }
  // When false, an Alloc that needs a new device buffer throws silk::Error instead: freeze the
  // arena after the first training step to prove the loop allocates nothing.
  void set_growth_allowed(bool allowed) { growth_allowed_ = allowed; }

  size_t reserved_bytes() const;                                 // device memory held
  size_t high_water_bytes() const { return high_water_bytes_; }  // most used at once
  size_t chunk_count() const { return chunks_.size(); }

 private:
  const cl::Runtime* rt_;
  size_t chunk_bytes_;
  std::vector<cl::Buffer> chunks_;
  Mark position_;
  bool growth_allowed_ = true;
  size_t high_water_bytes_ = 0;
};

}  // namespace silk
