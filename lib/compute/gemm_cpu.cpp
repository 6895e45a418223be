// The CPU-device backend of lib/compute/gemm.h: silk's own register-blocked kernels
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

#include "lib/compute/gemm_internal.h"

namespace silk::gemm_internal {

namespace {

// Rows per block and float16 vectors per block row: 12 x 32 is 24 accumulators of 16 floats, the
// largest block that leaves AVX-512's 32 registers room for the B vectors and one broadcast.
// Measured at the small preset's shapes on PoCL: 12 x 32 beat 8 x 32, 14 x 32, 6 x 64 and 8 x 48.
constexpr int kMr = 12;
constexpr int kNv = 2;
constexpr int kNr = 16 * kNv;
// A source with contiguous columns is packed by items of kRowPackColumns columns (8 of A's
// 12-row panels, 3 of B's 32-column panels), so that an item reads whole cache lines of each
// row; rows per item kSumRows when it also sums the columns (the row block of linear.cpp's
// ColumnSum, so db is summed in the same order), else 16.
constexpr int kRowPackColumns = 96;
static_assert(kRowPackColumns % kMr == 0 && kRowPackColumns % kNr == 0);
constexpr int64_t kSumRows = 64;
// MR and NV for gemm_cpu.cl, which has no defaults: these constants are their one definition.
const std::string kDefines =
    "#define MR " + std::to_string(kMr) + "\n#define NV " + std::to_string(kNv) + "\n";
// The block kernel for an op(A) whose k steps are MR consecutive floats (see gemm_block): packed
// (zero past row m), or transposed and read in place.
const std::string kPackedADefines = kDefines + "#define A_COLUMNS 1\n#define A_PADDED 1\n";
const std::string kColumnsADefines = kDefines + "#define A_COLUMNS 1\n#define A_PADDED 0\n";
// A row-major op(B) whose rows lie this many floats (4 KB) or more apart is packed too: read in
// place, every k step would touch a new page and the same L1 sets. Measured on the small train
// step: the second FFN layer's dW and dx (256 x 1024 x 2624, 2624 x 1024 x 256) went from 155 to
// 205 and from 230 to 255 GFLOP/s, the step 366 -> 343 ms.
constexpr int64_t kPackRowStride = 1024;
// A row-major op(A) (x W^T, dy W) with at least this many rows in all (m x batch) is read by a
// kernel whose leading dimension is a compile-time constant, so that the MR rows are constant
// offsets from one pointer (as in the A_COLUMNS loop; with MR row pointers the loop spills): the
// projections went from 237-257 to 280-300 GFLOP/s, one small step's GEMMs 251 -> 221 ms (min of
// 4 runs each, alternated). Fewer rows (one window's fill) keep the generic kernel: every ld is
// one more program to compile, which a first run would wait for.
constexpr int64_t kMinRowsForCompiledLd = 512;
// k beyond this is cut into balanced chunks; calls with fewer blocks than kSplitTiles and a long
// k compute pieces of k side by side.
constexpr int64_t kMaxChunk = 512;
constexpr int64_t kSplitTiles = 32;
// A C of this many floats (8 MB) or more is written once, in one pass over k, when op(A) is not
// transposed: every further chunk would read and write all of C again. Measured on the paper
// preset's projections (2624 x 4096 x 1024 NT: 244 -> 270-284 GFLOP/s; the train step 3-5 %
// faster in 5 of 5 alternated pairs); the weight gradients (op(A) transposed) keep their chunks
// (3072 x 1024 x 2624 TN: 230 in chunks, 192 in one pass).
constexpr int64_t kOnePassFloats = int64_t{2} << 20;
// The bytes of the swept operand (B panels, or A strips with blocks_first) that one sweep keeps
// in a core's cache: half of a 2 MiB L2. Beyond it the swept dimension goes in tiles (see
// gemm_block). Measured on the paper preset, whose swept operands are 2-8 MB: its projections
// 2-10 % faster per shape; with one-pass C (kOnePassFloats) the train step 8-14 % faster than
// one-pass C without tiles. The small preset's swept operands fit: no tiles there.
constexpr int64_t kTileBytes = int64_t{1} << 20;

int AsInt(int64_t v, const GemmCall& call) {
  if (v > INT_MAX || v < INT_MIN)
    throw Error(call.Shapes() + ": beyond the 2^31 elements the CPU GEMM kernels address");
  return static_cast<int>(v);
}

int64_t CeilDiv(int64_t a, int64_t b) { return (a + b - 1) / b; }

// What a pack of a source with contiguous columns also does (pack_row_panels; batch 1): the
// column sums per kSumRows rows to dst[sums_at + block * n + j] (sums_at >= 0), after masking
// the source by a ReLU's output and writing the masked values to `masked` (mask given).
struct PackExtras {
  int64_t sums_at = -1;
  const Tensor* mask = nullptr;
  const Tensor* masked = nullptr;
};

// Packs src(kk, j) = src[offset + kk * s_k + j * s_j] (k x n per batch, batch stride s_b) into
// `width`-column panels at dst[dst_offset + batch * (panels * k * width) + ...], with `extras`
// (s_j == 1).
void Pack(const cl::Runtime& rt, const GemmCall& call, const cl::Buffer& src, int64_t offset,
          int64_t s_k, int64_t s_j, int64_t s_b, int64_t k, int64_t n, int width,
          const cl::Buffer& dst, int64_t dst_offset, const PackExtras& extras = {}) {
  const int64_t sums_at = extras.sums_at;
  const int64_t panels = CeilDiv(n, width);
  if (s_j == 1) {
    if (width != kMr && width != kNr) throw Error(call.Shapes() + ": no row pack of that width");
    const int64_t rows = sums_at >= 0 ? kSumRows : 16;
    const std::string defines = kDefines + "#define PACK_WIDTH " + std::to_string(width) +
                                "\n#define PACK_PANELS " +
                                std::to_string(kRowPackColumns / width) + "\n";
    cl::Kernel kernel = rt.GetKernel("gemm_cpu.cl", "pack_row_panels", defines);
    kernel.SetArgs(src, AsInt(offset, call), AsInt(s_k, call), static_cast<cl_long>(s_b),
                   AsInt(k, call), AsInt(n, call), dst, AsInt(dst_offset, call),
                   static_cast<cl_long>(panels * k * width), AsInt(rows, call), dst,
                   AsInt(std::max<int64_t>(sums_at, 0), call), sums_at >= 0 ? 1 : 0,
                   extras.mask ? extras.mask->buffer : src,
                   extras.mask ? extras.mask->offset_arg() : 0,
                   extras.masked ? extras.masked->buffer : dst,
                   extras.masked ? extras.masked->offset_arg() : 0, extras.mask ? 1 : 0);
    rt.queue().Enqueue(kernel,
                       {static_cast<size_t>(CeilDiv(n, kRowPackColumns)),
                        static_cast<size_t>(CeilDiv(k, rows)), static_cast<size_t>(call.batch)},
                       {1, 1, 1});
    return;
  }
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

cl::Buffer CpuPackB(const cl::Runtime& rt, const GemmCall& call) {
  const bool tb = call.tb == Transpose::kYes;
  const int64_t b_k = tb ? 1 : call.ob.ld, b_j = tb ? call.ob.ld : 1;
  const int64_t panels = CeilDiv(call.n, kNr);
  cl::Buffer packed(rt.context(),
                    static_cast<size_t>(call.batch * panels * call.k * kNr) * sizeof(float));
  Pack(rt, call, call.b.buffer, call.b.offset, b_k, b_j, call.ob.batch_stride, call.k, call.n, kNr,
       packed, 0);
  return packed;
}

bool CpuGemm(const cl::Runtime& rt, const GemmCall& call, const cl::Buffer* packed_b,
             const Epilogue& epilogue) {
  const int64_t m = call.m, n = call.n, k = call.k, batch = call.batch;
  // op(A)(i, kk) = a[i * a_i + kk * a_k], op(B)(kk, j) = b[kk * b_k + j * b_j].
  const bool ta = call.ta == Transpose::kYes, tb = call.tb == Transpose::kYes;
  const int64_t a_i = ta ? 1 : call.oa.ld, a_k = ta ? call.oa.ld : 1;
  const int64_t b_k = tb ? 1 : call.ob.ld, b_j = tb ? call.ob.ld : 1;
  const int64_t blocks = CeilDiv(m, kMr), panels = CeilDiv(n, kNr);
  // A transposed has its rows strided by its leading dimension (a new page every k step when that
  // is large); packed, each k step reads kMr consecutive floats. It pays when the strip is read
  // by several panels; one panel reads it once anyway (measured: packing made the per-head
  // p^T dO products and the 81 x 32 x 20992 table gradient slower, the weight gradients faster;
  // reading the weight gradients' A in place through the one-pointer kernel instead made the
  // small step 319-328 -> 344-365 ms). Unpacked, its whole blocks still take that kernel
  // (per-head dv, dk: 120-135 -> 135-160 GFLOP/s).
  const bool pack_a = ta && panels >= 4;
  // Consecutive items share the operand they do not sweep: with fewer rows than columns, the
  // A chunk (k x m) is the smaller one to sweep once per panel, each B panel staying in cache
  // for all blocks (the weight gradients of the wide layers, 256 x 1024 x 2624); otherwise the
  // B chunk is swept once per block.
  const bool blocks_first = m < n;
  const bool pack_b = !packed_b && (tb || n % kNr != 0 || call.ob.ld >= kPackRowStride);
  // Few blocks and a long k (the relative-position table's gradient, 81 x 32 x bh*T): k is cut
  // into `parts` pieces computed side by side (as the batch dimension) into partial sums, which
  // one more kernel adds into C.
  const int64_t tiles = blocks * panels * batch;
  const bool split = !call.batched && tiles < kSplitTiles && k >= 4 * kMaxChunk;
  const int64_t parts =
      split ? std::min(CeilDiv(k, kMaxChunk / 2), CeilDiv(kSplitTiles, tiles)) : 1;
  const int64_t part_length = CeilDiv(k, parts);

  // The column sums of a transposed A, block by block as A is packed (scratch offset 0).
  if (epilogue.bias && epilogue.a_sums)
    throw Error(call.Shapes() + ": a bias epilogue and column sums in one call");
  const bool sums = epilogue.a_sums && pack_a && batch == 1 && !split;
  if (epilogue.a_relu_output) {
    if (!sums) return false;  // nothing launched: the caller masks and sums
    for (const Tensor* t : {epilogue.a_relu_output, epilogue.a_masked}) {
      if (!t || !t->contiguous() || t->numel() != k * m || call.oa.ld != m)
        throw Error(call.Shapes() + ": the ReLU mask and the masked A need A's contiguous shape");
    }
  }
  const int64_t sum_blocks = sums ? CeilDiv(k, kSumRows) : 0;
  const int64_t sums_floats = sum_blocks * m;
  const int64_t a_floats = pack_a ? batch * blocks * k * kMr : 0;
  const int64_t b_floats = pack_b ? batch * panels * k * kNr : 0;
  const int64_t partial_floats = split ? CeilDiv(k, part_length) * m * n : 0;
  const int64_t scratch_floats = sums_floats + a_floats + b_floats + partial_floats;
  const int64_t a_at = sums_floats, b_at = a_at + a_floats, partial_at = b_at + b_floats;
  cl::Buffer scratch;
  if (scratch_floats > 0) scratch = rt.Scratch(static_cast<size_t>(scratch_floats) * sizeof(float));

  // The block kernel's view of each operand (see gemm_block in cl_kernels/gemm_cpu.cl).
  struct View {
    cl::Buffer buffer;
    int64_t offset, step_k, row_or_col, panel, batch;
  };
  View av, bv;
  if (pack_a) {
    Pack(rt, call, call.a.buffer, call.a.offset, a_k, a_i, call.oa.batch_stride, k, m, kMr, scratch,
         a_at, {sums ? 0 : -1, epilogue.a_relu_output, epilogue.a_masked});
    av = {scratch, a_at, kMr, 1, k * kMr, blocks * k * kMr};
    if (sums) {
      const Tensor& db = *epilogue.a_sums;
      if (db.numel() != m || !db.contiguous())
        throw Error(call.Shapes() + ": column sums " + db.ShapeString() + " for " +
                    std::to_string(m) + " columns");
      cl::Kernel finish = rt.GetKernel("linear.cl", "column_sum_final");
      finish.SetArgs(scratch, db.buffer, db.offset_arg(), AsInt(m, call), AsInt(sum_blocks, call),
                     epilogue.accumulate_sums ? 1 : 0);
      rt.Launch1D(finish, static_cast<size_t>(m));
    }
  } else {
    av = {call.a.buffer, call.a.offset, a_k, a_i, kMr * a_i, call.oa.batch_stride};
  }
  if (packed_b) {
    bv = {*packed_b, 0, kNr, 1, k * kNr, panels * k * kNr};
  } else if (pack_b) {
    Pack(rt, call, call.b.buffer, call.b.offset, b_k, b_j, call.ob.batch_stride, k, n, kNr, scratch,
         b_at);
    bv = {scratch, b_at, kNr, 1, k * kNr, panels * k * kNr};
  } else {
    bv = {call.b.buffer, call.b.offset, b_k, 1, kNr, call.ob.batch_stride};
  }

  // Long k in chunks, one after the other: a chunk's panels stay in cache for all its blocks.
  const bool one_pass = !ta && m * n * batch >= kOnePassFloats;
  const int64_t chunks = one_pass ? 1 : CeilDiv(k, kMaxChunk);
  const int64_t chunk = CeilDiv(CeilDiv(k, chunks), 16) * 16;
  // The swept operand's tile: as many panels (or A strips) of one chunk as fit kTileBytes.
  const int64_t swept_bytes = std::min(chunk, k) * (blocks_first ? kMr : kNr) * 4;
  const int64_t swept_count = blocks_first ? blocks : panels;
  const int64_t tile_count = std::max<int64_t>(1, kTileBytes / swept_bytes);
  const int64_t tile = tile_count < swept_count ? tile_count : 0;

  // A row-major A of many rows gets its leading dimension compiled in (one program per ld).
  const bool a_ld = !ta && m * batch >= kMinRowsForCompiledLd;
  const std::string defines = pack_a ? kPackedADefines
                              : ta   ? kColumnsADefines
                              : a_ld
                                  ? kDefines + "#define A_LD " + std::to_string(call.oa.ld) + "\n"
                                  : kDefines;
  cl::Kernel kernel = rt.GetKernel("gemm_cpu.cl", "gemm_block", defines);
  // One launch over (panels, blocks, count): k steps k0 .. k0 + length - 1 of each operand; the
  // third dimension advances by the views' batch strides.
  auto launch = [&](const View& a_view, const View& b_view, int64_t k0, int64_t length,
                    int64_t count, float beta, const cl::Buffer& c, int64_t c_offset, int64_t ldc,
                    int64_t c_batch, float alpha, bool with_epilogue) {
    const int mode = !with_epilogue || !epilogue.bias ? 0 : epilogue.relu ? 2 : 1;
    kernel.SetArgs(
        AsInt(m, call), AsInt(n, call), AsInt(length, call), alpha, beta, a_view.buffer,
        AsInt(a_view.offset + k0 * a_view.step_k, call), AsInt(a_view.row_or_col, call),
        AsInt(a_view.step_k, call), AsInt(a_view.panel, call), static_cast<cl_long>(a_view.batch),
        b_view.buffer, AsInt(b_view.offset + k0 * b_view.step_k, call), AsInt(b_view.step_k, call),
        AsInt(b_view.panel, call), static_cast<cl_long>(b_view.batch), c, AsInt(c_offset, call),
        AsInt(ldc, call), static_cast<cl_long>(c_batch), mode ? epilogue.bias->buffer : c,
        mode ? AsInt(epilogue.bias->offset, call) : 0, mode, blocks_first ? 1 : 0,
        AsInt(tile, call));
    // One item per work-group: PoCL runs each as plain code (local sizes 2x1, 1x2, 1x4 and 8x1
    // measured no faster on the small train step).
    const size_t swept = static_cast<size_t>(blocks_first ? blocks : panels);
    const size_t outer = static_cast<size_t>(blocks_first ? panels : blocks);
    if (tile > 0)
      rt.queue().Enqueue(kernel, {swept * outer, 1, static_cast<size_t>(count)}, {1, 1, 1});
    else
      rt.queue().Enqueue(kernel, {swept, outer, static_cast<size_t>(count)}, {1, 1, 1});
  };

  if (split) {
    // The full-length parts in one launch (part s starts at k step s * part_length), the rest,
    // if any, in a second; then C = alpha * (their sum) + beta * C.
    const int64_t full = k / part_length, rest = k - full * part_length;
    View a_parts = av, b_parts = bv;
    a_parts.batch = part_length * av.step_k;
    b_parts.batch = part_length * bv.step_k;
    const int64_t partial = partial_at;
    launch(a_parts, b_parts, 0, part_length, full, 0.0f, scratch, partial, n, m * n, 1.0f, false);
    if (rest)
      launch(av, bv, full * part_length, rest, 1, 0.0f, scratch, partial + full * m * n, n, m * n,
             1.0f, false);
    cl::Kernel sum = rt.GetKernel("gemm_cpu.cl", "sum_split_k", kDefines);
    sum.SetArgs(scratch, AsInt(partial, call), AsInt(full + (rest ? 1 : 0), call), AsInt(m, call),
                AsInt(n, call), call.alpha, call.beta, call.c.buffer, AsInt(call.c.offset, call),
                AsInt(call.oc.ld, call));
    rt.Launch2D(sum, static_cast<size_t>(n), static_cast<size_t>(m));
    return false;
  }

  for (int64_t k0 = 0; k0 < k; k0 += chunk) {
    launch(av, bv, k0, std::min(chunk, k - k0), batch, k0 == 0 ? call.beta : 1.0f, call.c.buffer,
           call.c.offset, call.oc.ld, call.oc.batch_stride, call.alpha, k0 + chunk >= k);
  }
  return !epilogue.a_sums || sums;
}

}  // namespace silk::gemm_internal
