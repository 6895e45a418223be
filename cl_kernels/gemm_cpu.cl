// GEMM for CPU OpenCL devices (PoCL's pthread device): C = alpha op(A) op(B) + beta C, row-major,
// optionally batched (dimension 2 of the range). Written for a device where a work-item is a loop
// iteration of plain compiled code: no local memory, no barriers; each work-item computes an
// MR x NR block of C in MR * NV float16 accumulators (registers), reading one MR-row strip of
// op(A) and one NR-column panel of op(B) over k. NR = 16 * NV.
//
// Specialised by prepended #defines (lib/compute/gemm_cpu.cpp): MR (rows per block), NV (float16
// vectors per row of a block); PACK_WIDTH and PACK_PANELS (pack_row_panels); A_COLUMNS and
// A_PADDED, or A_LD (the loops over k of gemm_block). Strides are in floats. See docs/runtime.md, "GEMM backends".

#if !defined(MR) || !defined(NV)
#error "MR and NV must be defined (prepended by lib/compute/gemm_cpu.cpp)"
#endif
#define NR (16 * NV)

// Packs src(kk, j) = src[kk * s_k + j * s_j] (k x n, batch b at b * s_b) into panels of `width`
// columns: dst[b * d_b + (panel * k + kk) * width + jj] = src(kk, panel * width + jj), zero past
// column n. Item (kb, panel, b) packs rows kk = 16 kb .. 16 kb + 15 of one panel. When the source
// is contiguous along k (s_k == 1, e.g. a weight W (n, k) read as W^T), each of the panel's
// columns is read as 16 consecutive floats and scattered into the (L1-resident) block.
__kernel void pack_panels(__global const float* src, int src_off, int s_k, int s_j, long s_b, int k,
                          int n, int width, __global float* dst, int dst_off, long d_b) {
  const int kb = get_global_id(0), panel = get_global_id(1), b = get_global_id(2);
  const int k0 = kb * 16;
  if (k0 >= k) return;
  const int j0 = panel * width;
  const int kn = min(16, k - k0), jn = min(width, n - j0);
  __global const float* s = src + src_off + b * s_b + (long)k0 * s_k + (long)j0 * s_j;
  __global float* d = dst + dst_off + b * d_b + ((long)panel * k + k0) * width;
  if (s_k == 1 && kn == 16) {
    for (int jj = 0; jj < jn; ++jj) {
      const float16 v = vload16(0, s + (long)jj * s_j);
      d[0 * width + jj] = v.s0, d[1 * width + jj] = v.s1, d[2 * width + jj] = v.s2;
      d[3 * width + jj] = v.s3, d[4 * width + jj] = v.s4, d[5 * width + jj] = v.s5;
      d[6 * width + jj] = v.s6, d[7 * width + jj] = v.s7, d[8 * width + jj] = v.s8;
      d[9 * width + jj] = v.s9, d[10 * width + jj] = v.sa, d[11 * width + jj] = v.sb;
      d[12 * width + jj] = v.sc, d[13 * width + jj] = v.sd, d[14 * width + jj] = v.se;
      d[15 * width + jj] = v.sf;
    }
    for (int t = 0; t < 16; ++t)
      for (int jj = jn; jj < width; ++jj) d[t * width + jj] = 0.0f;
    return;
  }
  if (s_j == 1 && jn == width && width % 4 == 0) {  // whole rows, contiguous: 4 floats at a time
    for (int t = 0; t < kn; ++t) {
      __global const float* row = s + (long)t * s_k;
      __global float* out = d + t * width;
      for (int jj = 0; jj < width; jj += 4) vstore4(vload4(0, row + jj), 0, out + jj);
    }
    return;
  }
  for (int t = 0; t < kn; ++t) {
    __global const float* row = s + (long)t * s_k;
    __global float* out = d + t * width;
    for (int jj = 0; jj < jn; ++jj) out[jj] = row[(long)jj * s_j];
    for (int jj = jn; jj < width; ++jj) out[jj] = 0.0f;
  }
}

// The same layout from a source whose columns are contiguous (s_j == 1: a row-major B, or a
// transposed A such as the dy of a weight gradient dy^T x), into panels of PACK_WIDTH columns
// (MR for A, NR for B; prepended with PACK_PANELS, the panels of one item). Item (group, kb, b)
// takes rows rows_per_item * kb .. + rows_per_item - 1 of PACK_PANELS consecutive panels, row
// by row: PACK_PANELS * PACK_WIDTH contiguous floats of each row, read as whole cache lines,
// each piece written into its panel, zero past column n. With `sums` (batch 1) the item also
// writes the sums of its rows, kept in registers and added in row order, to
// partial[partial_off + kb * n + j]: the first pass of a column sum (column_sum_final in
// linear.cl adds the blocks), so that the bias gradient of a Linear costs no pass over dy of its
// own. With `use_mask` (batch 1) the source is first masked by a ReLU's output, src(kk, j) = 0
// where mask(kk, j) <= 0 (mask, and masked, in src's layout), and the masked values are also
// written to masked(kk, j): the gradient before a ReLU, packed for the weight gradient and
// written row-major for the input gradient.
#ifdef PACK_WIDTH
__kernel void pack_row_panels(__global const float* src, int src_off, int s_k, long s_b, int k,
                              int n, __global float* dst, int dst_off, long d_b,
                              int rows_per_item, __global float* partial, int partial_off,
                              int sums, __global const float* mask, int mask_off,
                              __global float* masked, int masked_off, int use_mask) {
  const int group = get_global_id(0), kb = get_global_id(1), b = get_global_id(2);
  const int k0 = kb * rows_per_item, j0 = group * PACK_PANELS * PACK_WIDTH;
  if (k0 >= k || j0 >= n) return;
  const int kn = min(rows_per_item, k - k0);
  float4 sum[PACK_PANELS][PACK_WIDTH / 4];
#pragma unroll
  for (int p = 0; p < PACK_PANELS; ++p) {
#pragma unroll
    for (int q = 0; q < PACK_WIDTH / 4; ++q) sum[p][q] = 0.0f;
  }
  __global float* d = dst + dst_off + b * d_b + ((long)(j0 / PACK_WIDTH) * k + k0) * PACK_WIDTH;
  for (int t = 0; t < kn; ++t) {
    const long at = (long)(k0 + t) * s_k + j0;
    __global const float* row = src + src_off + b * s_b + at;
    __global const float* y = mask + mask_off + at;
    __global float* g = masked + masked_off + at;
#pragma unroll
    for (int p = 0; p < PACK_PANELS; ++p) {
      const int c0 = j0 + p * PACK_WIDTH;  // the panel's first column
      if (c0 >= n) break;
      __global float* out = d + (long)p * k * PACK_WIDTH + t * PACK_WIDTH;
      if (c0 + PACK_WIDTH <= n) {
#pragma unroll
        for (int q = 0; q < PACK_WIDTH / 4; ++q) {
          float4 v = vload4(0, row + p * PACK_WIDTH + 4 * q);
          if (use_mask) {
            v = select((float4)(0.0f), v, isgreater(vload4(0, y + p * PACK_WIDTH + 4 * q), 0.0f));
            vstore4(v, 0, g + p * PACK_WIDTH + 4 * q);
          }
          vstore4(v, 0, out + 4 * q);
          sum[p][q] += v;
        }
      } else {  // the matrix's last, partial panel: zero past column n
        float piece[PACK_WIDTH];
        for (int c = 0; c < PACK_WIDTH; ++c) {
          const int j = p * PACK_WIDTH + c;
          float v = c0 + c < n ? row[j] : 0.0f;
          if (use_mask && c0 + c < n) g[j] = v = y[j] > 0.0f ? v : 0.0f;
          piece[c] = v;
        }
#pragma unroll
        for (int q = 0; q < PACK_WIDTH / 4; ++q) {
          const float4 v = vload4(q, piece);
          vstore4(v, 0, out + 4 * q);
          sum[p][q] += v;
        }
      }
    }
  }
  if (!sums) return;
  __global float* out = partial + partial_off + (long)kb * n;
#pragma unroll
  for (int p = 0; p < PACK_PANELS; ++p) {
#pragma unroll
    for (int q = 0; q < PACK_WIDTH / 4; ++q) {
      const int j = j0 + p * PACK_WIDTH + 4 * q;
      if (j + 4 <= n) {
        vstore4(sum[p][q], 0, out + j);
      } else {
        if (j < n) out[j] = sum[p][q].s0;
        if (j + 1 < n) out[j + 1] = sum[p][q].s1;
        if (j + 2 < n) out[j + 2] = sum[p][q].s2;
      }
    }
  }
}
#endif

// op(A)(i, kk) = a[a_off + b * a_b + block * a_p + (i - MR*block) * a_i + kk * a_k]: a row-major
// or transposed matrix (a_p = MR * a_i), or A packed in MR-wide panels (a_i = 1, a_k = MR,
// a_p = k_total * MR).
// op(B)(kk, j) = bm[b_off + b * b_b + panel * b_p + kk * b_k + (j - NR*panel)]: B packed in NR-wide
// panels (b_k = NR, b_p = k_total * NR) or a row-major B whose n is a multiple of NR read in place
// (b_k = its row stride, b_p = NR). Rows past m read row m-1 (their results are not stored), so the
// loop has no tail; columns past n are zero in a packed B and not stored. Item (panel, block, b),
// or (block, panel, b) with blocks_first, computes C rows MR*block .. +MR-1, columns NR*panel ..
// +NR-1 of batch b. beta == 0 never reads C. epilogue 1 adds bias[bias_off + j] to every row as C
// is stored, 2 also applies ReLU (the Linear layer's bias and activation, fused); 0 leaves bias
// unread.
__kernel void gemm_block(int m, int n, int k, float alpha, float beta, __global const float* a,
                         int a_off, int a_i, int a_k, int a_p, long a_b, __global const float* bm,
                         int b_off, int b_k, int b_p, long b_b, __global float* c, int c_off,
                         int ldc, long c_b, __global const float* bias, int bias_off, int epilogue,
                         int blocks_first, int tile) {
  // Consecutive items (PoCL walks dimension 0 fastest and hands out runs of it) sweep the panels
  // for one block, sharing its A strip, or with blocks_first the blocks for one panel, sharing the
  // B panel. The swept dimension goes in tiles of `tile` (dimension 0 then numbers blocks x
  // panels): a tile's panels (or strips) stay in the core's L2 while every block (or panel) of
  // the other dimension sweeps them. tile 0: dimension 0 is the swept one, 1 the other.
  int panel, block;
  if (tile > 0) {
    const int blocks = (m + MR - 1) / MR, panels = (n + NR - 1) / NR;
    const int swept = blocks_first ? blocks : panels, outer = blocks_first ? panels : blocks;
    const int id = get_global_id(0), t = id / (tile * outer), r = id - t * tile * outer;
    const int w = min(tile, swept - t * tile);
    const int s = t * tile + r % w, o = r / w;
    panel = blocks_first ? o : s;
    block = blocks_first ? s : o;
  } else {
    panel = get_global_id(blocks_first ? 1 : 0);
    block = get_global_id(blocks_first ? 0 : 1);
  }
  const int b = get_global_id(2);
  const int i0 = block * MR, j0 = panel * NR;
  if (i0 >= m || j0 >= n) return;
  __global const float* A = a + a_off + b * a_b + (long)block * a_p;
  __global const float* B = bm + b_off + b * b_b + (long)panel * b_p;
  float16 acc[MR][NV];
#pragma unroll
  for (int r = 0; r < MR; ++r) {
#pragma unroll
    for (int v = 0; v < NV; ++v) acc[r][v] = 0.0f;
  }
  const int last = m - 1 - i0;
#if defined(A_COLUMNS) || defined(A_LD)
  // One pointer and constant offsets for the MR rows of op(A), so every A scalar is a broadcast
  // load folded into its FMA, instead of MR row pointers that spill out of the integer
  // registers. A_COLUMNS: a_i == 1, the MR rows at one k step are MR consecutive floats, a_k
  // apart from one k step to the next (A packed in MR-row panels, a_k = MR, rows past m zero:
  // A_PADDED; or a transposed A read in place, a_k = its leading dimension). A_LD: a row-major A
  // (a_k == 1) whose leading dimension a_i is the compile-time A_LD. A block past row m of an
  // unpadded A takes the loop below.
#ifdef A_COLUMNS
#define A_ROW_STRIDE 1
#define A_K_STEP a_k
#define A_WHOLE (A_PADDED || last >= MR - 1)
#else
#define A_ROW_STRIDE A_LD
#define A_K_STEP 1
#define A_WHOLE (last >= MR - 1)
#endif
  if (A_WHOLE) {
    for (int kk = 0; kk < k; ++kk) {
      float16 bv[NV];
#pragma unroll
      for (int v = 0; v < NV; ++v) bv[v] = vload16(v, B);
      B += b_k;
#pragma unroll
      for (int r = 0; r < MR; ++r) {
        const float16 av = A[r * A_ROW_STRIDE];
#pragma unroll
        for (int v = 0; v < NV; ++v) acc[r][v] = fma(av, bv[v], acc[r][v]);
      }
      A += A_K_STEP;
    }
  } else
#endif
  {
    __global const float* row[MR];
#pragma unroll
    for (int r = 0; r < MR; ++r) row[r] = A + (long)min(r, last) * a_i;
    for (int kk = 0; kk < k; ++kk) {
      float16 bv[NV];
#pragma unroll
      for (int v = 0; v < NV; ++v) bv[v] = vload16(v, B);
      B += b_k;
      const long o = (long)kk * a_k;
#pragma unroll
      for (int r = 0; r < MR; ++r) {
        const float16 av = row[r][o];
#pragma unroll
        for (int v = 0; v < NV; ++v) acc[r][v] = fma(av, bv[v], acc[r][v]);
      }
    }
  }
  __global float* C = c + c_off + b * c_b + (long)i0 * ldc + j0;
  const int rows = min(MR, m - i0), cols = min(NR, n - j0);
#pragma unroll
  for (int r = 0; r < MR; ++r) {
    if (r >= rows) continue;
    __global float* out = C + (long)r * ldc;
    if (cols == NR) {
#pragma unroll
      for (int v = 0; v < NV; ++v) {
        float16 x = alpha * acc[r][v];
        if (beta != 0.0f) x = fma((float16)beta, vload16(v, out), x);
        if (epilogue) x += vload16(v, bias + bias_off + j0);
        if (epilogue == 2) x = fmax(x, 0.0f);
        vstore16(x, v, out);
      }
    } else {
      float t[NR];
#pragma unroll
      for (int v = 0; v < NV; ++v) vstore16(acc[r][v], v, t);
      for (int j = 0; j < cols; ++j) {
        float x = alpha * t[j] + (beta != 0.0f ? beta * out[j] : 0.0f);
        if (epilogue) x += bias[bias_off + j0 + j];
        if (epilogue == 2) x = fmax(x, 0.0f);
        out[j] = x;
      }
    }
  }
}

// Split k: c[i, j] = alpha * (sum over s < parts of partial[partial_off + (s m + i) n + j])
// + beta * c[i, j]
// (beta == 0 never reads c). One item per element.
__kernel void sum_split_k(__global const float* partial, int partial_off, int parts, int m, int n,
                          float alpha, float beta, __global float* c, int c_off, int ldc) {
  const int j = get_global_id(0), i = get_global_id(1);
  if (i >= m || j >= n) return;
  float sum = 0.0f;
  for (int s = 0; s < parts; ++s) sum += partial[partial_off + ((long)s * m + i) * n + j];
  __global float* out = c + c_off + (long)i * ldc + j;
  *out = alpha * sum + (beta != 0.0f ? beta * *out : 0.0f);
}
