#pragma once

// What lib/compute/gemm.cpp hands to a GEMM backend: one checked call
// (lib/compute/gemm_clblast.cpp, lib/compute/gemm_cpu.cpp). Not part of the public interface.

#include <cstdint>
#include <string>

#include "lib/compute/gemm.h"

namespace silk::gemm_internal {

// A 2-D (or, batched, 3-D) row-major operand: rows x cols, row stride ld, batch stride.
struct Operand {
  int64_t rows, cols, ld, batch_stride;
};

struct GemmCall {
  Transpose ta, tb;
  float alpha, beta;
  const Tensor& a;
  const Tensor& b;
  const Tensor& c;
  Operand oa, ob, oc;
  int64_t m, n, k, batch;
  bool batched;
  std::string Shapes() const;  // "Gemm (a (m, k)^T, b ..., c ...)" for error messages
};

void ClblastGemm(const cl::Runtime& rt, const GemmCall& call);
// What the CPU backend does beside the product: the Linear layer's bias (and ReLU) added as C
// is stored (GemmWeights), or the column sums of a transposed A (the bias gradient, the column
// sums of dy in dW = dy^T x) written or, with accumulate_sums, added to a_sums as A is packed
// (GemmWeightGradient). A call asks for one of the two. With a_relu_output (and a_sums), A is
// first masked by a ReLU's output (0 where a_relu_output <= 0, A's shape) and the masked A is
// written to a_masked (the Linear+ReLU backward's d_pre).
struct Epilogue {
  const Tensor* bias = nullptr;
  bool relu = false;
  const Tensor* a_sums = nullptr;
  bool accumulate_sums = false;
  const Tensor* a_relu_output = nullptr;
  const Tensor* a_masked = nullptr;
};

// `packed_b`, when given, is op(B) already in the CPU kernel's panel layout (CpuPackB). Returns
// whether `epilogue` was applied (the bias not when k is split across items, the sums only when
// A is packed). A call with a_relu_output that cannot mask as it packs launches nothing and
// returns false.
bool CpuGemm(const cl::Runtime& rt, const GemmCall& call, const cl::Buffer* packed_b = nullptr,
             const Epilogue& epilogue = {});
// op(B) of `call` (a weight read transposed) packed into a buffer of its own.
cl::Buffer CpuPackB(const cl::Runtime& rt, const GemmCall& call);

}  // namespace silk::gemm_internal
