#include "lib/compute/tensor.h"

#include <algorithm>
#include <climits>

namespace silk {

namespace {

constexpr size_t kAlignBytes = 256;

void CheckShape(const Shape& shape, const char* what) {
  if (shape.empty() || shape.size() > kMaxTensorDims) {
    throw Error(std::string(what) + ": a tensor has 1 to 4 dimensions, not " +
                std::to_string(shape.size()));
  }
  for (int64_t n : shape) {
    if (n < 1) throw Error(std::string(what) + ": tensor dimensions must be >= 1");
  }
}

int64_t Product(const Shape& shape) {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

// Calls f(flat_host_index, buffer_element_index) for every element of t in row-major order.
template <typename F>
void ForEachElement(const Tensor& t, F&& f) {
  std::array<int64_t, kMaxTensorDims> index{};
  const int64_t n = t.numel();
  for (int64_t flat = 0; flat < n; ++flat) {
    int64_t element = t.offset;
    for (int d = 0; d < t.rank; ++d) element += index[d] * t.strides[d];
    f(flat, element);
    for (int d = t.rank - 1; d >= 0; --d) {
      if (++index[d] < t.shape[d]) break;
      index[d] = 0;
    }
  }
}

// [first, last] elements addressed by t (for one read of the whole span).
std::pair<int64_t, int64_t> Span(const Tensor& t) {
  int64_t last = t.offset;
  for (int d = 0; d < t.rank; ++d) last += (t.shape[d] - 1) * t.strides[d];
  return {t.offset, last};
}

}  // namespace

int64_t Tensor::numel() const {
  int64_t n = 1;
  for (int d = 0; d < rank; ++d) n *= shape[d];
  return n;
}

int64_t Tensor::rows() const {
  int64_t n = 1;
  for (int d = 0; d + 1 < rank; ++d) n *= shape[d];
  return n;
}

bool Tensor::contiguous() const {
  int64_t expected = 1;
  for (int d = rank - 1; d >= 0; --d) {
    if (shape[d] != 1 && strides[d] != expected) return false;
    expected *= shape[d];
  }
  return true;
}

std::string Tensor::ShapeString() const {
  std::string text = "(";
  for (int d = 0; d < rank; ++d) text += (d ? ", " : "") + std::to_string(shape[d]);
  return text + ")";
}

int Tensor::offset_arg() const {
  if (offset + numel() > INT_MAX) {
    throw Error("tensor " + ShapeString() + " at offset " + std::to_string(offset) +
                " is beyond the 2^31 elements a kernel can address");
  }
  return static_cast<int>(offset);
}

Tensor Tensor::Reshape(const Shape& new_shape) const {
  if (!contiguous()) throw Error("Reshape of the non-contiguous tensor " + ShapeString());
  Shape shape_out = new_shape;
  int inferred = -1;
  int64_t known = 1;
  for (size_t i = 0; i < shape_out.size(); ++i) {
    if (shape_out[i] == -1) {
      if (inferred >= 0) throw Error("Reshape: only one dimension may be -1");
      inferred = static_cast<int>(i);
    } else {
      known *= shape_out[i];
    }
  }
  if (inferred >= 0 && known > 0) shape_out[inferred] = numel() / known;
  CheckShape(shape_out, "Reshape");
  if (Product(shape_out) != numel()) {
    throw Error("Reshape of " + ShapeString() + " to a shape of " +
                std::to_string(Product(shape_out)) + " elements");
  }
  return TensorOver(buffer, offset, shape_out);
}

Tensor Tensor::Slice(int d, int64_t start, int64_t length) const {
  if (d < 0) d += rank;
  if (d < 0 || d >= rank || start < 0 || length < 1 || start + length > shape[d]) {
    throw Error("Slice [" + std::to_string(start) + ", +" + std::to_string(length) +
                ") of dimension " + std::to_string(d) + " of " + ShapeString() +
                " is out of range");
  }
  Tensor view = *this;
  view.offset += start * strides[d];
  view.shape[d] = length;
  return view;
}

Tensor Tensor::Select(int d, int64_t index) const {
  if (d < 0) d += rank;
  if (rank < 2) throw Error("Select needs a tensor of 2 or more dimensions, not " + ShapeString());
  Tensor view = Slice(d, index, 1);
  for (int i = d; i + 1 < rank; ++i) {
    view.shape[i] = view.shape[i + 1];
    view.strides[i] = view.strides[i + 1];
  }
  view.shape[rank - 1] = 0;
  view.strides[rank - 1] = 0;
  --view.rank;
  return view;
}

Tensor TensorOver(const cl::Buffer& buffer, int64_t offset, const Shape& shape) {
  CheckShape(shape, "TensorOver");
  Tensor t;
  t.buffer = buffer;
  t.offset = offset;
  t.rank = static_cast<int>(shape.size());
  int64_t stride = 1;
  for (int d = t.rank - 1; d >= 0; --d) {
    t.shape[d] = shape[d];
    t.strides[d] = stride;
    stride *= shape[d];
  }
  if (static_cast<size_t>(offset + stride) * sizeof(float) > buffer.bytes()) {
    throw Error("tensor of shape " + t.ShapeString() + " at offset " + std::to_string(offset) +
                " does not fit its buffer of " + std::to_string(buffer.bytes()) + " bytes");
  }
  return t;
}

Tensor MakeTensor(const cl::Runtime& rt, const Shape& shape) {
  CheckShape(shape, "MakeTensor");
  return TensorOver(cl::Buffer(rt.context(), Product(shape) * sizeof(float)), 0, shape);
}

void Upload(const cl::Runtime& rt, const Tensor& t, const std::vector<float>& host) {
  if (static_cast<int64_t>(host.size()) != t.numel()) {
    throw Error("Upload of " + std::to_string(host.size()) + " floats into a tensor " +
                t.ShapeString());
  }
  if (t.contiguous()) {
    rt.queue().Write(t.buffer, t.offset * sizeof(float), host.size() * sizeof(float), host.data());
    return;
  }
  // Read-modify-write of the span so elements between the view's rows are kept.
  // Not a structured binding: C++17 lambdas may not capture one (clang refuses; gcc allows).
  const int64_t first = Span(t).first, last = Span(t).second;
  std::vector<float> span(last - first + 1);
  rt.queue().Read(t.buffer, first * sizeof(float), span.size() * sizeof(float), span.data());
  ForEachElement(t, [&](int64_t flat, int64_t element) { span[element - first] = host[flat]; });
  rt.queue().Write(t.buffer, first * sizeof(float), span.size() * sizeof(float), span.data());
}

std::vector<float> Download(const cl::Runtime& rt, const Tensor& t) {
  std::vector<float> host(t.numel());
  if (t.contiguous()) {
    rt.queue().Read(t.buffer, t.offset * sizeof(float), host.size() * sizeof(float), host.data());
    return host;
  }
  const int64_t first = Span(t).first, last = Span(t).second;  // (see Upload)
  std::vector<float> span(last - first + 1);
  rt.queue().Read(t.buffer, first * sizeof(float), span.size() * sizeof(float), span.data());
  ForEachElement(t, [&](int64_t flat, int64_t element) { host[flat] = span[element - first]; });
  return host;
}

void CopyTensor(const cl::Runtime& rt, const Tensor& src, const Tensor& dst) {
  if (!src.contiguous() || !dst.contiguous() || src.numel() != dst.numel()) {
    throw Error("CopyTensor from " + src.ShapeString() + " to " + dst.ShapeString() +
                ": both must be contiguous with the same number of elements");
  }
  rt.queue().Copy(src.buffer, src.offset * sizeof(float), dst.buffer, dst.offset * sizeof(float),
                  src.numel() * sizeof(float));
}

Arena::Arena(const cl::Runtime& rt, size_t chunk_bytes) : rt_(&rt), chunk_bytes_(chunk_bytes) {}

Tensor Arena::Alloc(const Shape& shape) {
  CheckShape(shape, "Arena::Alloc");
  const size_t bytes =
      (Product(shape) * sizeof(float) + kAlignBytes - 1) / kAlignBytes * kAlignBytes;
  // The first chunk from the current position on with room; chunks are visited in order, so
  // the same sequence of Alloc calls after Reset() lands on the same memory.
  while (position_.chunk < chunks_.size() &&
         position_.offset_bytes + bytes > chunks_[position_.chunk].bytes()) {
    ++position_.chunk;
    position_.offset_bytes = 0;
  }
  if (position_.chunk == chunks_.size()) {
    if (!growth_allowed_) {
      throw Error("Arena::Alloc of a tensor of " + std::to_string(bytes) +
                  " bytes needs a new device buffer, but growth is frozen");
    }
    chunks_.emplace_back(rt_->context(), std::max(bytes, chunk_bytes_));
    position_.offset_bytes = 0;
  }
  Tensor t = TensorOver(chunks_[position_.chunk],
                        static_cast<int64_t>(position_.offset_bytes / sizeof(float)), shape);
  position_.offset_bytes += bytes;
  size_t used = position_.offset_bytes;
  for (size_t i = 0; i < position_.chunk; ++i) used += chunks_[i].bytes();
  high_water_bytes_ = std::max(high_water_bytes_, used);
  return t;
}

size_t Arena::reserved_bytes() const {
  size_t total = 0;
  for (const cl::Buffer& b : chunks_) total += b.bytes();
  return total;
}

}  // namespace silk
