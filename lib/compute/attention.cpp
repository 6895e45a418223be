#include "lib/compute/attention.h"

#include <cmath>
#include <random>

#include "lib/compute/gemm.h"
#include "lib/compute/row_layout.h"

namespace silk {
namespace {

constexpr const char* kFile = "attention.cl";
// relpos_reduce_backward's work-group size; attention.cl gets it as RELPOS_GROUP, through the
// defines every program of that file is built with.
constexpr size_t kRelposGroup = 64;
const std::string kDefines = "#define RELPOS_GROUP " + std::to_string(kRelposGroup) + "\n";

void Require(bool ok, const std::string& what) {
  if (!ok) throw Error("attention: " + what);
}

void FillZero(const cl::Runtime& rt, const Tensor& t) {
  Require(t.contiguous(), "zero fill needs a contiguous tensor, got " + t.ShapeString());
  const float zero = 0.0f;
  SILK_CL_CHECK(clEnqueueFillBuffer(rt.queue().get(), t.buffer.get(), &zero, sizeof(float),
                                    static_cast<size_t>(t.offset) * sizeof(float),
                                    static_cast<size_t>(t.numel()) * sizeof(float), 0, nullptr,
                                    nullptr));
}

// Copies between (batch*T, parts*d) rows and (parts, batch*heads, T, d_head) head blocks.
void Permute(const cl::Runtime& rt, const char* kernel_name, const Tensor& src, const Tensor& dst,
             int batch, int length, int heads, int d_head, int parts) {
  cl::Kernel k = rt.GetKernel(kFile, kernel_name, kDefines);
  k.SetArgs(src.buffer, src.offset_arg(), dst.buffer, dst.offset_arg(), batch, length, heads,
            d_head, parts);
  // One work-item per (row, part, head) slice of d_head floats.
  rt.Launch1D(k, static_cast<size_t>(batch) * length * parts * heads);
}

void UniformFill(const cl::Runtime& rt, const Tensor& t, double bound, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> dist(-bound, bound);
  std::vector<float> host(static_cast<size_t>(t.numel()));
  for (float& x : host) x = static_cast<float>(dist(rng));
  Upload(rt, t, host);
}

}  // namespace

RelativePositionTable::RelativePositionTable(const cl::Runtime& rt, int d_head)
    : rt_(&rt), d_head_(d_head) {
  Require(d_head > 0, "d_head must be positive");
  w.l1_weight = MakeTensor(rt, {d_head, 1});
  w.l1_bias = MakeTensor(rt, {d_head});
  w.prelu_weight = MakeTensor(rt, {1});
  w.l2_weight = MakeTensor(rt, {d_head, d_head});
  w.l2_bias = MakeTensor(rt, {d_head});
  g.l1_weight = MakeTensor(rt, {d_head, 1});
  g.l1_bias = MakeTensor(rt, {d_head});
  g.prelu_weight = MakeTensor(rt, {1});
  g.l2_weight = MakeTensor(rt, {d_head, d_head});
  g.l2_bias = MakeTensor(rt, {d_head});
  for (const NamedParameter& p : Parameters()) FillZero(rt, p.grad);
  Initialize(0);
}

std::vector<RelativePositionTable::NamedParameter> RelativePositionTable::Parameters() const {
  return {{"l1.weight", w.l1_weight, g.l1_weight, true},
          {"l1.bias", w.l1_bias, g.l1_bias, false},
          {"act.weight", w.prelu_weight, g.prelu_weight, false},
          {"l2.weight", w.l2_weight, g.l2_weight, true},
          {"l2.bias", w.l2_bias, g.l2_bias, false}};
}

void RelativePositionTable::Initialize(uint64_t seed) {
  std::mt19937_64 rng(seed);
  UniformFill(*rt_, w.l1_weight, 1.0, rng);  // fan_in 1
  UniformFill(*rt_, w.l1_bias, 1.0, rng);
  Upload(*rt_, w.prelu_weight, {0.25f});
  const double bound = 1.0 / std::sqrt(static_cast<double>(d_head_));
  UniformFill(*rt_, w.l2_weight, bound, rng);
  UniformFill(*rt_, w.l2_bias, bound, rng);
}

Tensor RelativePositionTable::Forward(Arena& arena, int length, Tensor* d_table) {
  Require(length >= 1, "sequence length must be at least 1");
  const cl::Runtime& rt = *rt_;
  length_ = length;
  const int64_t n = 2 * length - 1;
  pre_ = arena.Alloc({n, d_head_});
  hidden_ = arena.Alloc({n, d_head_});
  Tensor table = arena.Alloc({n, d_head_});
  cl::Kernel hidden = rt.GetKernel(kFile, "relpos_hidden_forward", kDefines);
  hidden.SetArgs(w.l1_weight.buffer, w.l1_weight.offset_arg(), w.l1_bias.buffer,
                 w.l1_bias.offset_arg(), w.prelu_weight.buffer, w.prelu_weight.offset_arg(),
                 pre_.buffer, pre_.offset_arg(), hidden_.buffer, hidden_.offset_arg(), length,
                 d_head_);
  rt.Launch1D(hidden, static_cast<size_t>(n * d_head_));
  cl::Kernel bias = rt.GetKernel(kFile, "broadcast_rows", kDefines);
  bias.SetArgs(w.l2_bias.buffer, w.l2_bias.offset_arg(), table.buffer, table.offset_arg(),
               static_cast<int>(n), d_head_);
  rt.Launch1D(bias, static_cast<size_t>(n * d_head_));
  Gemm(rt, Transpose::kNo, Transpose::kYes, 1.0f, hidden_, w.l2_weight, 1.0f, table);
  if (d_table) {
    *d_table = arena.Alloc({n, d_head_});
    FillZero(rt, *d_table);
  }
  return table;
}

void RelativePositionTable::Backward(Arena& arena, const Tensor& d_table, bool accumulate) {
  const cl::Runtime& rt = *rt_;
  const int64_t n = 2 * length_ - 1;
  Require(length_ > 0 && d_table.rows() == n && d_table.cols() == d_head_,
          "table gradient " + d_table.ShapeString() + " does not match the last Forward");
  const Arena::Mark mark = arena.mark();
  Tensor d_hidden = arena.Alloc({n, d_head_});
  Gemm(rt, Transpose::kNo, Transpose::kNo, 1.0f, d_table, w.l2_weight, 0.0f, d_hidden);
  Gemm(rt, Transpose::kYes, Transpose::kNo, 1.0f, d_table, hidden_, accumulate ? 1.0f : 0.0f,
       g.l2_weight);
  cl::Kernel first = rt.GetKernel(kFile, "relpos_hidden_backward", kDefines);
  first.SetArgs(d_hidden.buffer, d_hidden.offset_arg(), pre_.buffer, pre_.offset_arg(),
                w.prelu_weight.buffer, w.prelu_weight.offset_arg(), g.l1_weight.buffer,
                g.l1_weight.offset_arg(), g.l1_bias.buffer, g.l1_bias.offset_arg(), length_,
                d_head_, accumulate ? 1 : 0);
  rt.Launch1D(first, static_cast<size_t>(d_head_));
  cl::Kernel reduce = rt.GetKernel(kFile, "relpos_reduce_backward", kDefines);
  reduce.SetArgs(d_hidden.buffer, d_hidden.offset_arg(), pre_.buffer, pre_.offset_arg(),
                 d_table.buffer, d_table.offset_arg(), g.prelu_weight.buffer,
                 g.prelu_weight.offset_arg(), g.l2_bias.buffer, g.l2_bias.offset_arg(), length_,
                 d_head_, accumulate ? 1 : 0);
  rt.LaunchGroups(reduce, 1, kRelposGroup);
  arena.Rewind(mark);
}

RelativeAttention::RelativeAttention(const cl::Runtime& rt, int num_heads)
    : rt_(&rt), num_heads_(num_heads) {
  Require(num_heads > 0, "the number of heads must be positive");
}

Tensor RelativeAttention::Forward(Arena& arena, const Tensor& qkv, const Tensor& table, int batch) {
  const cl::Runtime& rt = *rt_;
  Require(qkv.contiguous() && qkv.rank == 2,
          "qkv must be a contiguous (batch*T, 3d) matrix, got " + qkv.ShapeString());
  Require(batch > 0 && qkv.rows() % batch == 0 && qkv.cols() % (3 * num_heads_) == 0,
          "qkv " + qkv.ShapeString() + " does not split into batch " + std::to_string(batch) +
              " and " + std::to_string(num_heads_) + " heads");
  const int length = static_cast<int>(qkv.rows() / batch);
  const int d = static_cast<int>(qkv.cols() / 3);
  const int d_head = d / num_heads_;
  Require(table.contiguous() && table.rows() == 2 * length - 1 && table.cols() == d_head,
          "relative table " + table.ShapeString() + " does not fit T = " + std::to_string(length) +
              ", d_head = " + std::to_string(d_head));
  batch_ = batch;
  length_ = length;
  d_head_ = d_head;
  table_ = table;
  const bool fits = d_head % 16 == 0 && d_head <= kMaxFusedHead && length <= kMaxFusedLength;
  Require(path_ != AttentionPath::kFused || fits,
          "the fused path needs d_head a multiple of 16 up to " + std::to_string(kMaxFusedHead) +
              " and T <= " +
              std::to_string(kMaxFusedLength) + ", got d_head " + std::to_string(d_head) + ", T " +
              std::to_string(length));
  fused_ = path_ == AttentionPath::kFused ||
           (path_ == AttentionPath::kAuto && fits && rt.gemm_backend() == cl::GemmBackend::kCpu);
  if (fused_) return FusedForward(arena, qkv, batch);
  qkv_ = Tensor();
  const int64_t bh = static_cast<int64_t>(batch) * num_heads_;
  const int64_t n_rel = 2 * length - 1;

  heads_ = arena.Alloc({3, bh, length, d_head});
  probs_ = arena.Alloc({bh * length, length});
  Tensor out = arena.Alloc({static_cast<int64_t>(batch) * length, d});
  const Arena::Mark mark = arena.mark();
  Tensor relative = arena.Alloc({bh * length, n_rel});
  Tensor heads_out = arena.Alloc({bh, length, d_head});

  Permute(rt, "rows_to_heads", qkv, heads_, batch, length, num_heads_, d_head, 3);
  const Tensor q = heads_.Select(0, 0), k = heads_.Select(0, 1), v = heads_.Select(0, 2);
  const Tensor probs3 = probs_.Reshape({bh, length, length});
  GemmBatched(rt, Transpose::kNo, Transpose::kYes, 1.0f, q, k, 0.0f, probs3);
  Gemm(rt, Transpose::kNo, Transpose::kYes, 1.0f, q.Reshape({bh * length, d_head}), table, 0.0f,
       relative);
  const int rows = static_cast<int>(bh * length);
  LaunchRowKernel(rt, row_layout_, kFile, kDefines, "relative_softmax_forward", rows, length,
                  probs_.buffer, probs_.offset_arg(), relative.buffer, relative.offset_arg(), rows,
                  length, static_cast<float>(1.0 / std::sqrt(static_cast<double>(d_head))));
  GemmBatched(rt, Transpose::kNo, Transpose::kNo, 1.0f, probs3, v, 0.0f, heads_out);
  Permute(rt, "heads_to_rows", heads_out, out, batch, length, num_heads_, d_head, 1);
  arena.Rewind(mark);
  return out;
}

Tensor RelativeAttention::Backward(Arena& arena, const Tensor& d_out, const Tensor& d_table) {
  const cl::Runtime& rt = *rt_;
  const int length = length_, d_head = d_head_, d = num_heads_ * d_head_;
  const int64_t bh = static_cast<int64_t>(batch_) * num_heads_;
  const int64_t n_rel = 2 * length - 1;
  Require(length > 0, "Backward before Forward");
  Require(d_out.contiguous() && d_out.rows() == batch_ * length && d_out.cols() == d,
          "output gradient " + d_out.ShapeString() + " does not match the last Forward");
  Require(d_table.contiguous() && d_table.rows() == n_rel && d_table.cols() == d_head,
          "table gradient " + d_table.ShapeString() + " does not match the last Forward");

  if (fused_) return FusedBackward(arena, d_out, d_table);
  Tensor d_qkv = arena.Alloc({static_cast<int64_t>(batch_) * length, 3 * d});
  const Arena::Mark mark = arena.mark();
  Tensor d_heads_out = arena.Alloc({bh, length, d_head});
  Tensor d_probs = arena.Alloc({bh * length, length});
  Tensor d_relative = arena.Alloc({bh * length, n_rel});
  Tensor d_heads = arena.Alloc({3, bh, length, d_head});

  const Tensor q = heads_.Select(0, 0), k = heads_.Select(0, 1), v = heads_.Select(0, 2);
  const Tensor dq = d_heads.Select(0, 0), dk = d_heads.Select(0, 1), dv = d_heads.Select(0, 2);
  const Tensor probs3 = probs_.Reshape({bh, length, length});
  const Tensor d_probs3 = d_probs.Reshape({bh, length, length});

  Permute(rt, "rows_to_heads", d_out, d_heads_out, batch_, length, num_heads_, d_head, 1);
  GemmBatched(rt, Transpose::kNo, Transpose::kYes, 1.0f, d_heads_out, v, 0.0f, d_probs3);
  GemmBatched(rt, Transpose::kYes, Transpose::kNo, 1.0f, probs3, d_heads_out, 0.0f, dv);
  const int rows = static_cast<int>(bh * length);
  // The group layout spreads a row's 2T - 1 relative columns over the group.
  LaunchRowKernel(rt, row_layout_, kFile, kDefines, "relative_softmax_backward", rows,
                  2 * length - 1, d_probs.buffer, d_probs.offset_arg(), probs_.buffer,
                  probs_.offset_arg(), d_relative.buffer, d_relative.offset_arg(), rows, length,
                  static_cast<float>(1.0 / std::sqrt(static_cast<double>(d_head))));
  // d_probs now holds d_logit (before the 1/sqrt(d_head) scale, which it includes).
  GemmBatched(rt, Transpose::kNo, Transpose::kNo, 1.0f, d_probs3, k, 0.0f, dq);
  const Tensor dq2 = dq.Reshape({bh * length, d_head});
  Gemm(rt, Transpose::kNo, Transpose::kNo, 1.0f, d_relative, table_, 1.0f, dq2);
  GemmBatched(rt, Transpose::kYes, Transpose::kNo, 1.0f, d_probs3, q, 0.0f, dk);
  Gemm(rt, Transpose::kYes, Transpose::kNo, 1.0f, d_relative, q.Reshape({bh * length, d_head}),
       1.0f, d_table);
  Permute(rt, "heads_to_rows", d_heads, d_qkv, batch_, length, num_heads_, d_head, 3);
  arena.Rewind(mark);
  return d_qkv;
}

namespace {

constexpr const char* kFusedFile = "attention_cpu.cl";

// The fused kernels' #defines, and their padded key count 16 * JV.
std::string FusedDefines(int d_head, int length, int* keys) {
  const int jv = (length + 15) / 16;
  *keys = 16 * jv;
  return "#define DH " + std::to_string(d_head) + "\n#define JV " + std::to_string(jv) + "\n";
}

}  // namespace

Tensor RelativeAttention::FusedForward(Arena& arena, const Tensor& qkv, int batch) {
  const cl::Runtime& rt = *rt_;
  const int length = length_, d_head = d_head_;
  int keys = 0;
  const std::string defines = FusedDefines(d_head, length, &keys);
  const int64_t bh = static_cast<int64_t>(batch) * num_heads_;
  qkv_ = qkv;
  heads_ = Tensor();
  probs_ = arena.Alloc({bh * length, length});
  Tensor out = arena.Alloc({static_cast<int64_t>(batch) * length, num_heads_ * d_head});
  const Arena::Mark mark = arena.mark();
  Tensor transposed = arena.Alloc({d_head, length - 1 + keys});
  Tensor scratch = arena.Alloc({bh, d_head + 2, keys});
  cl::Kernel transpose = rt.GetKernel(kFusedFile, "relative_table_transpose", defines);
  transpose.SetArgs(table_.buffer, table_.offset_arg(), transposed.buffer, transposed.offset_arg(),
                    length);
  rt.LaunchGroups(transpose, static_cast<size_t>(d_head), 1);
  cl::Kernel forward = rt.GetKernel(kFusedFile, "attention_forward_fused", defines);
  forward.SetArgs(qkv.buffer, qkv.offset_arg(), transposed.buffer, transposed.offset_arg(),
                  probs_.buffer, probs_.offset_arg(), out.buffer, out.offset_arg(), scratch.buffer,
                  scratch.offset_arg(), batch, num_heads_, length,
                  static_cast<float>(1.0 / std::sqrt(static_cast<double>(d_head))));
  // One item per work-group: each item is a whole head's attention.
  rt.LaunchGroups(forward, static_cast<size_t>(bh), 1);
  arena.Rewind(mark);
  return out;
}

Tensor RelativeAttention::FusedBackward(Arena& arena, const Tensor& d_out, const Tensor& d_table) {
  const cl::Runtime& rt = *rt_;
  const int length = length_, d_head = d_head_, d = num_heads_ * d_head_;
  int keys = 0;
  const std::string defines = FusedDefines(d_head, length, &keys);
  const int64_t n_rel = 2 * length - 1;
  Tensor d_qkv = arena.Alloc({static_cast<int64_t>(batch_) * length, 3 * d});
  const Arena::Mark mark = arena.mark();
  Tensor partial = arena.Alloc({batch_, n_rel, d_head});
  Tensor ds = arena.Alloc({batch_, length + d_head + 1, keys});
  cl::Kernel backward = rt.GetKernel(kFusedFile, "attention_backward_fused", defines);
  backward.SetArgs(qkv_.buffer, qkv_.offset_arg(), table_.buffer, table_.offset_arg(),
                   probs_.buffer, probs_.offset_arg(), d_out.buffer, d_out.offset_arg(),
                   d_qkv.buffer, d_qkv.offset_arg(), partial.buffer, partial.offset_arg(),
                   ds.buffer, ds.offset_arg(), batch_, num_heads_, length,
                   static_cast<float>(1.0 / std::sqrt(static_cast<double>(d_head))));
  rt.LaunchGroups(backward, static_cast<size_t>(batch_), 1);
  cl::Kernel reduce = rt.GetKernel(kFusedFile, "relative_table_reduce", defines);
  const int count = static_cast<int>(n_rel * d_head);
  reduce.SetArgs(partial.buffer, partial.offset_arg(), d_table.buffer, d_table.offset_arg(), batch_,
                 count);
  rt.Launch1D(reduce, static_cast<size_t>(count));
  arena.Rewind(mark);
  return d_qkv;
}

}  // namespace silk
