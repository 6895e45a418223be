// The CPU-device backend of lib/gemm.h: silk's own register-blocked kernels
// (cl_kernels/gemm_cpu.cl), for PoCL's pthread device and other CPU OpenCL drivers.
//
// One call is at most three launches: pack op(B) into NR-column panels (skipped when B is
// row-major with n a multiple of NR: the kernel reads it in place), pack op(A) into MR-row panels
// when A is transposed (its rows are then strided; packed, each k step reads MR consecutive
// floats), then the block kernel over (panels, row blocks, batch). Long k is cut into chunks
// (later chunks accumulate with beta 1), so that the panels a chunk reads stay in the core's
// cache. Packed operands live in the runtime's scratch buffer.

#include <algorithm>
#include <climits>
#include <string>

#include "lib/gemm_internal.h"

namespace silk::gemm_internal {

namespace {

// Rows per block and float16 vectors per block row: 12 x 32 is 24 accumulators of 16 floats, the
// largest block that leaves AVX-512's 32 registers room for the B vectors and one broadcast.
// Measured at the small preset's shapes on PoCL: 12 x 32 beat 8 x 32, 14 x 32, 6 x 64 and 8 x 48.
constexpr int kMr = 12;
constexpr int kNv = 2;
constexpr int kNr = 16 * kNv;
const char kDefines[] = "#define MR 12\n#define NV 2\n";
// k beyond this is split into balanced chunks.
constexpr int64_t kMaxChunk = 512;

int AsInt(int64_t v, const GemmCall& call) {
  if (v > INT_MAX || v < INT_MIN)
    throw Error(call.Shapes() + ": beyond the 2^31 elements the CPU GEMM kernels address");
  return static_cast<int>(v);
}

int64_t CeilDiv(int64_t a, int64_t b) { return (a + b - 1) / b; }

// Packs src(kk, j) = src[offset + kk * s_k + j * s_j] (k x n per batch, batch stride s_b) into
// `width`-column panels at dst[dst_offset + batch * (panels * k * width) + ...].
void Pack(const cl::Runtime& rt, const GemmCall& call, const cl::Buffer& src, int64_t offset,
          int64_t s_k, int64_t s_j, int64_t s_b, int64_t k, int64_t n, int width,
          const cl::Buffer& dst, int64_t dst_offset) {
  const int64_t panels = CeilDiv(n, width);
  cl::Kernel kernel = rt.GetKernel("gemm_cpu.cl", "pack_panels", kDefines);
  kernel.SetArgs(src, AsInt(offset, call), AsInt(s_k, call), AsInt(s_j, call),
                 static_cast<cl_long>(s_b), AsInt(k, call), AsInt(n, call), width, dst,
                 AsInt(dst_offset, call), static_cast<cl_long>(panels * k * width));
  rt.queue().Enqueue(kernel,
                     {static_cast<size_t>(CeilDiv(k, 16)), static_cast<size_t>(panels),
                      static_cast<size_t>(call.batch)},
                     {1, 1, 1});
}

}  // namespace

void CpuGemm(const cl::Runtime& rt, const GemmCall& call) {
  const int64_t m = call.m, n = call.n, k = call.k, batch = call.batch;
  // op(A)(i, kk) = a[i * a_i + kk * a_k], op(B)(kk, j) = b[kk * b_k + j * b_j].
  const bool ta = call.ta == Transpose::kYes, tb = call.tb == Transpose::kYes;
  const int64_t a_i = ta ? 1 : call.oa.ld, a_k = ta ? call.oa.ld : 1;
  const int64_t b_k = tb ? 1 : call.ob.ld, b_j = tb ? call.ob.ld : 1;
  const int64_t blocks = CeilDiv(m, kMr), panels = CeilDiv(n, kNr);
  const bool pack_a = ta;
  const bool pack_b = tb || n % kNr != 0;
  const int64_t a_floats = pack_a ? batch * blocks * k * kMr : 0;
  const int64_t b_floats = pack_b ? batch * panels * k * kNr : 0;
  cl::Buffer scratch;
  if (a_floats + b_floats > 0)
    scratch = rt.Scratch(static_cast<size_t>(a_floats + b_floats) * sizeof(float));

  // The block kernel's view of each operand (see gemm_block in cl_kernels/gemm_cpu.cl).
  struct View {
    cl::Buffer buffer;
    int64_t offset, step_k, row_or_col, panel, batch;
  };
  View av, bv;
  if (pack_a) {
    Pack(rt, call, call.a.buffer, call.a.offset, a_k, a_i, call.oa.batch_stride, k, m, kMr, scratch,
         0);
    av = {scratch, 0, kMr, 1, k * kMr, blocks * k * kMr};
  } else {
    av = {call.a.buffer, call.a.offset, a_k, a_i, kMr * a_i, call.oa.batch_stride};
  }
  if (pack_b) {
    Pack(rt, call, call.b.buffer, call.b.offset, b_k, b_j, call.ob.batch_stride, k, n, kNr, scratch,
         a_floats);
    bv = {scratch, a_floats, kNr, 1, k * kNr, panels * k * kNr};
  } else {
    bv = {call.b.buffer, call.b.offset, b_k, 1, kNr, call.ob.batch_stride};
  }

  cl::Kernel kernel = rt.GetKernel("gemm_cpu.cl", "gemm_block", kDefines);
  const int64_t chunks = CeilDiv(k, kMaxChunk);
  const int64_t chunk = CeilDiv(CeilDiv(k, chunks), 16) * 16;
  for (int64_t k0 = 0; k0 < k; k0 += chunk) {
    const int64_t length = std::min(chunk, k - k0);
    kernel.SetArgs(AsInt(m, call), AsInt(n, call), AsInt(length, call), call.alpha,
                   k0 == 0 ? call.beta : 1.0f, av.buffer, AsInt(av.offset + k0 * av.step_k, call),
                   AsInt(av.row_or_col, call), AsInt(av.step_k, call), AsInt(av.panel, call),
                   static_cast<cl_long>(av.batch), bv.buffer,
                   AsInt(bv.offset + k0 * bv.step_k, call), AsInt(bv.step_k, call),
                   AsInt(bv.panel, call), static_cast<cl_long>(bv.batch), call.c.buffer,
                   AsInt(call.c.offset, call), AsInt(call.oc.ld, call),
                   static_cast<cl_long>(call.oc.batch_stride));
    rt.queue().Enqueue(kernel,
                       {static_cast<size_t>(panels), static_cast<size_t>(blocks),
                        static_cast<size_t>(batch)},
                       {1, 1, 1});
  }
}

}  // namespace silk::gemm_internal
