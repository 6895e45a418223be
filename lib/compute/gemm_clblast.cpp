// The CLBlast backend of lib/compute/gemm.h: GPUs (and any device, with --gemm clblast).

#include <clblast.h>

#include <string>
#include <utility>

#include "lib/compute/clblast_tuning.h"
#include "lib/compute/gemm_internal.h"

namespace silk::gemm_internal {

namespace {

clblast::Transpose ToClblast(Transpose t) {
  return t == Transpose::kYes ? clblast::Transpose::kYes : clblast::Transpose::kNo;
}

std::string StatusName(clblast::StatusCode status) {
  const int code = static_cast<int>(status);
  if (code <= 0 && code >= -70) return cl::ErrorName(code);  // shared with OpenCL
  switch (status) {
    case clblast::StatusCode::kNotImplemented:
      return "kNotImplemented";
    case clblast::StatusCode::kInvalidMatrixA:
      return "kInvalidMatrixA";
    case clblast::StatusCode::kInvalidMatrixB:
      return "kInvalidMatrixB";
    case clblast::StatusCode::kInvalidMatrixC:
      return "kInvalidMatrixC";
    case clblast::StatusCode::kInvalidVectorX:
      return "kInvalidVectorX";
    case clblast::StatusCode::kInvalidVectorY:
      return "kInvalidVectorY";
    case clblast::StatusCode::kInvalidDimension:
      return "kInvalidDimension";
    case clblast::StatusCode::kInvalidLeadDimA:
      return "kInvalidLeadDimA";
    case clblast::StatusCode::kInvalidLeadDimB:
      return "kInvalidLeadDimB";
    case clblast::StatusCode::kInvalidLeadDimC:
      return "kInvalidLeadDimC";
    case clblast::StatusCode::kInsufficientMemoryA:
      return "kInsufficientMemoryA";
    case clblast::StatusCode::kInsufficientMemoryB:
      return "kInsufficientMemoryB";
    case clblast::StatusCode::kInsufficientMemoryC:
      return "kInsufficientMemoryC";
    case clblast::StatusCode::kInvalidBatchCount:
      return "kInvalidBatchCount";
    case clblast::StatusCode::kInvalidOverrideKernel:
      return "kInvalidOverrideKernel";
    case clblast::StatusCode::kMissingOverrideParameter:
      return "kMissingOverrideParameter";
    case clblast::StatusCode::kInvalidLocalMemUsage:
      return "kInvalidLocalMemUsage";
    case clblast::StatusCode::kNoHalfPrecision:
      return "kNoHalfPrecision";
    case clblast::StatusCode::kNoDoublePrecision:
      return "kNoDoublePrecision";
    case clblast::StatusCode::kUnexpectedError:
      return "kUnexpectedError";
    default:
      return "CLBlast status " + std::to_string(code);
  }
}

// An operand as CLBlast receives it: (buffer, offset in floats). CLBlast's indirect GEMM copies
// every operand that does not start at offset 0 of its buffer into a temporary (NoTempBuffer in
// its xgemm.hpp), and silk's operands live at offsets of arena and parameter buffers. A
// sub-buffer starting at the operand gives CLBlast offset 0 and saves the copy, when the offset
// meets the device's base-address alignment (128 bytes on PoCL; arena tensors and parameters are
// 256-byte aligned). The sub-buffer is a view, no memory; released after the call, OpenCL keeps
// it until the GEMM's kernels have finished.
struct Located {
  cl::Buffer region;  // the sub-buffer, when one was made
  cl_mem mem;
  size_t offset;
};

Located AtZeroOffset(const cl::Runtime& rt, const Tensor& t, const Operand& o, int64_t batch) {
  const size_t origin = static_cast<size_t>(t.offset) * sizeof(float);
  // Exactly the operand's extent, so that the sub-buffers of one call never overlap.
  const size_t extent =
      static_cast<size_t>((batch - 1) * o.batch_stride + (o.rows - 1) * o.ld + o.cols) *
      sizeof(float);
  const size_t align = rt.device().base_address_align_bytes;
  if (origin == 0 || align == 0 || origin % align != 0 || origin + extent > t.buffer.bytes())
    return {cl::Buffer(), t.buffer.get(), static_cast<size_t>(t.offset)};
  cl::Buffer region = t.buffer.Region(origin, extent);
  cl_mem mem = region.get();
  return {std::move(region), mem, 0};
}

}  // namespace

void ClblastGemm(const cl::Runtime& rt, const GemmCall& call) {
  EnsureClblastTuning(rt.device());  // once per device: the tuned kernel parameters
  cl_command_queue queue = rt.queue().get();
  // Row-major C = op(A) op(B) is, in the same memory, column-major C^T = op(B)^T op(A)^T, so
  // CLBlast is called column-major with the operands swapped. Asked for row-major, CLBlast's
  // indirect GEMM computes C in a temporary and transposes it back (and transposes different
  // inputs); column-major, C is written in place and the weight-gradient GEMMs (dW = dy^T x)
  // need no copy at all. See docs/performance.md, "GEMM layout".
  clblast::StatusCode status;
  const int64_t batch = call.batched ? call.batch : 1;
  const Located la = AtZeroOffset(rt, call.a, call.oa, batch),
                lb = AtZeroOffset(rt, call.b, call.ob, batch),
                lc = AtZeroOffset(rt, call.c, call.oc, batch);
  if (call.batched && (la.offset || lb.offset || lc.offset)) {
    // CLBlast's strided-batched GEMM computes wrong products from operands at a nonzero offset
    // once it takes its indirect kernel (measured on PoCL: 64 x 64 x 64 per batch, every result
    // off; CLBlast 1.5.3), so an operand that cannot start a sub-buffer (an offset off the
    // base-address alignment) takes one GEMM per batch instead.
    for (int64_t i = 0; i < call.batch; ++i) {
      const Tensor a = call.a.Select(0, i), b = call.b.Select(0, i), c = call.c.Select(0, i);
      ClblastGemm(rt, GemmCall{call.ta, call.tb, call.alpha, call.beta, a, b, c, call.oa, call.ob,
                               call.oc, call.m, call.n, call.k, 1, false});
    }
    return;
  }
  if (call.batched) {
    status = clblast::GemmStridedBatched<float>(
        clblast::Layout::kColMajor, ToClblast(call.tb), ToClblast(call.ta), call.n, call.m, call.k,
        call.alpha, lb.mem, lb.offset, call.ob.ld, call.ob.batch_stride, la.mem, la.offset,
        call.oa.ld, call.oa.batch_stride, call.beta, lc.mem, lc.offset, call.oc.ld,
        call.oc.batch_stride, call.batch, &queue, nullptr);
  } else {
    // CLBlast's temporaries come from the runtime's scratch buffer instead of an allocation per
    // call. (The size is over-allocated by sizeof(float) in case CLBlast counts elements.)
    size_t temp_size = 0;
    status = clblast::GemmTempBufferSize<float>(
        clblast::Layout::kColMajor, ToClblast(call.tb), ToClblast(call.ta), call.n, call.m, call.k,
        lb.offset, call.ob.ld, la.offset, call.oa.ld, lc.offset, call.oc.ld, &queue, temp_size);
    cl::Buffer temp;
    if (status == clblast::StatusCode::kSuccess && temp_size > 0)
      temp = rt.Scratch(temp_size * sizeof(float));
    if (status == clblast::StatusCode::kSuccess) {
      status = clblast::Gemm<float>(
          clblast::Layout::kColMajor, ToClblast(call.tb), ToClblast(call.ta), call.n, call.m,
          call.k, call.alpha, lb.mem, lb.offset, call.ob.ld, la.mem, la.offset, call.oa.ld,
          call.beta, lc.mem, lc.offset, call.oc.ld, &queue, nullptr, temp ? temp.get() : nullptr);
    }
  }
  if (status != clblast::StatusCode::kSuccess) {
    throw Error("CLBlast " + call.Shapes() + " failed: " + StatusName(status));
  }
}

}  // namespace silk::gemm_internal
