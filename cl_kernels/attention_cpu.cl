// The attention of one layer fused into one item per window and head, for CPU OpenCL devices
// (lib/compute/attention.cpp chooses it with the `cpu` GEMM backend). The same function as the
// products and softmax kernels of attention.cl (see there for the layouts), without their
// intermediate tensors: an item reads its head's q, k and v where the qkv Linear wrote them
// (rows (b*T + t), columns part*d + h*DH + e), keeps a T x T block in cache, and writes the
// output (or, backward, d_qkv) in the row layout, so that no head permutation and no relative
// logits (T x (2T-1) per row) go through memory, and only the T x T relative terms the softmax
// uses are computed.
//
// Specialised by prepended #defines (lib/compute/attention.cpp): DH (d_head, a multiple of 16)
// and JV (float16 vectors per row of keys: T <= 16 * JV).
#if !defined(DH) || !defined(JV)
#error "DH and JV must be defined"
#endif

#define KW (16 * JV)  // keys per row, padded
#define EV (DH / 16)  // float16 vectors per head row

// rt[e * rtw + c] = table[c * DH + e] for c < 2T - 1, zero up to rtw = T - 1 + KW: the table
// transposed, so that for query i the relative terms of 16 consecutive keys are one vector load
// (c = T - 1 - i + j). One item per e.
__kernel void relative_table_transpose(__global const float* table, int table_off,
                                       __global float* rt, int rt_off, int length) {
  const int e = get_global_id(0);
  if (e >= DH) return;
  const int width = 2 * length - 1, rtw = length - 1 + KW;
  for (int c = 0; c < rtw; ++c)
    rt[rt_off + e * rtw + c] = c < width ? table[table_off + c * DH + e] : 0.0f;
}

// dst[e * KW + j] = rows[j * ld + e] for j < length, zero up to KW: a head's k or v transposed,
// keys padded to whole vectors.
void transpose_keys(__global const float* rows, const int ld, const int length,
                    __global float* dst) {
  for (int e = 0; e < DH; ++e)
    for (int j = 0; j < KW; ++j) dst[e * KW + j] = j < length ? rows[(long)j * ld + e] : 0.0f;
}

// z (the row's JV vectors of q.k + q.R, unscaled; lanes past key T - 1 anything) becomes its
// softmax probabilities, written to row[0 .. KW) (0 past key T - 1).
void softmax_row(float16* z, const int length, const float scale, __global float* row) {
  const int16 lane = (int16)(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  float16 m = (float16)(-INFINITY);
#pragma unroll
  for (int u = 0; u < JV; ++u) {
    z[u] = select((float16)(-INFINITY), z[u] * scale, lane + 16 * u < (int16)(length));
    m = fmax(m, z[u]);
  }
  const float row_max = horizontal_max(m);
  float16 s = 0.0f;
#pragma unroll
  for (int u = 0; u < JV; ++u) {
    z[u] = exp(z[u] - row_max);  // 0 past key T - 1
    s += z[u];
  }
  const float inv = 1.0f / horizontal_sum(s);
#pragma unroll
  for (int u = 0; u < JV; ++u) vstore16(z[u] * inv, u, row);
}

// row[0 .. T) to dst: whole vectors, then the rest.
void copy_row(__global const float* row, const int length, __global float* dst) {
  const int vectors = length / 16;
  for (int u = 0; u < vectors; ++u) vstore16(vload16(u, row), u, dst);
  for (int j = vectors * 16; j < length; ++j) dst[j] = row[j];
}

// Item b * heads + h: probs rows (b*H + h)*T + i (the layout of attention.cl) and out rows
// b*T + i, columns h*DH .. h*DH + DH - 1.
//   probs(i, j) = softmax_j((q_i . k_j + q_i . R[j - i + T - 1]) * scale)
//   out_i = sum_j probs(i, j) v_j
// Query rows go two at a time (i0 and i1 = i0 + 1, or i0 again for the last of an odd T),
// sharing each load of k and v.
__kernel void attention_forward_fused(__global const float* qkv, int qkv_off,
                                      __global const float* rt, int rt_off, __global float* probs,
                                      int probs_off, __global float* out, int out_off,
                                      __global float* scratch, int scratch_off, int batch,
                                      int heads, int length, float scale) {
  const int item = get_global_id(0);
  if (item >= batch * heads) return;
  const int b = item / heads, h = item - b * heads;
  const int d = heads * DH, ld = 3 * d, rtw = length - 1 + KW;
  __global const float* q = qkv + qkv_off + (long)b * length * ld + h * DH;
  __global const float* k = q + d;
  __global const float* v = q + 2 * d;
  __global float* p = probs + probs_off + (long)item * length * length;
  __global float* o = out + out_off + (long)b * length * d + h * DH;
  // The item's scratch (in cache; private arrays made PoCL split every vector load): k
  // transposed, kt[e * KW + j] (zero past key T - 1), and two rows of probabilities.
  __global float* kt = scratch + scratch_off + (long)item * (DH + 2) * KW;
  __global float* row0 = kt + DH * KW;
  __global float* row1 = row0 + KW;
  transpose_keys(k, ld, length, kt);
  for (int i0 = 0; i0 < length; i0 += 2) {
    const int i1 = min(i0 + 1, length - 1);
    __global const float* q0 = q + (long)i0 * ld;
    __global const float* q1 = q + (long)i1 * ld;
    __global const float* r0 = rt + rt_off + (length - 1 - i0);
    __global const float* r1 = rt + rt_off + (length - 1 - i1);
    float16 z0[JV], z1[JV];
#pragma unroll
    for (int u = 0; u < JV; ++u) z0[u] = z1[u] = 0.0f;
    for (int e = 0; e < DH; ++e) {
      const float16 a0 = (float16)(q0[e]), a1 = (float16)(q1[e]);
#pragma unroll
      for (int u = 0; u < JV; ++u) {
        // Loaded vectors go straight into FMAs (a sum of two loads made PoCL split both into
        // 2-float pieces).
        const float16 kv = vload16(u, kt + e * KW);
        z0[u] = fma(a0, vload16(u, r0 + e * rtw), fma(a0, kv, z0[u]));
        z1[u] = fma(a1, vload16(u, r1 + e * rtw), fma(a1, kv, z1[u]));
      }
    }
    softmax_row(z0, length, scale, row0);
    softmax_row(z1, length, scale, row1);
    copy_row(row0, length, p + (long)i0 * length);
    copy_row(row1, length, p + (long)i1 * length);
    float16 acc0[EV], acc1[EV];
#pragma unroll
    for (int w = 0; w < EV; ++w) acc0[w] = acc1[w] = 0.0f;
    for (int j = 0; j < length; ++j) {
      const float16 p0 = (float16)(row0[j]), p1 = (float16)(row1[j]);
#pragma unroll
      for (int w = 0; w < EV; ++w) {
        const float16 vj = vload16(w, v + (long)j * ld);
        acc0[w] = fma(p0, vj, acc0[w]);
        acc1[w] = fma(p1, vj, acc1[w]);
      }
    }
#pragma unroll
    for (int w = 0; w < EV; ++w) {
      vstore16(acc0[w], w, o + (long)i0 * d);
      vstore16(acc1[w], w, o + (long)i1 * d);
    }
  }
}

// Item b: every head of window b, given the probabilities of the forward and d_out (rows b*T + i,
// columns h*DH + e). Writes d_qkv (the layout of qkv; every element) and the window's share of
// the table gradient to partial[b * (2T - 1) * DH + c * DH + e] (summed over its heads;
// relative_table_reduce adds the windows). `ds_scratch`: (T + DH + 1) * KW floats per window.
//
//   ds(i, j) = scale * probs(i, j) * (dP(i, j) - sum_j' probs(i, j') dP(i, j')),
//   dP(i, j) = d_out_i . v_j
//   dq_i = sum_j ds(i, j) (k_j + R[j - i + T - 1]),  dk_j = sum_i ds(i, j) q_i,
//   dv_j = sum_i probs(i, j) d_out_i,  dR[c] = sum_i ds(i, c - (T - 1) + i) q_i.
__kernel void attention_backward_fused(
    __global const float* qkv, int qkv_off, __global const float* table, int table_off,
    __global const float* probs, int probs_off, __global const float* d_out, int d_out_off,
    __global float* d_qkv, int d_qkv_off, __global float* partial, int partial_off,
    __global float* ds_scratch, int ds_off, int batch, int heads, int length, float scale) {
  const int b = get_global_id(0);
  if (b >= batch) return;
  const int d = heads * DH, ld = 3 * d, width = 2 * length - 1;
  __global float* dr = partial + partial_off + (long)b * width * DH;
  // The item's scratch: d_logit of one head (T x KW), v transposed (vt[e * KW + j], zero past
  // key T - 1) and one row of probabilities.
  __global float* ds = ds_scratch + ds_off + (long)b * (length + DH + 1) * KW;
  __global float* vt = ds + length * KW;
  __global float* row = vt + DH * KW;
  for (int c = 0; c < width * DH; ++c) dr[c] = 0.0f;
  for (int h = 0; h < heads; ++h) {
    __global const float* q = qkv + qkv_off + (long)b * length * ld + h * DH;
    __global const float* k = q + d;
    __global const float* v = q + 2 * d;
    __global const float* p = probs + probs_off + (long)(b * heads + h) * length * length;
    __global const float* g = d_out + d_out_off + (long)b * length * d + h * DH;
    __global float* dq = d_qkv + d_qkv_off + (long)b * length * ld + h * DH;
    __global float* dk = dq + d;
    __global float* dv = dq + 2 * d;
    transpose_keys(v, ld, length, vt);
    for (int j = length; j < KW; ++j) row[j] = 0.0f;
    for (int i = 0; i < length; ++i) {
      __global const float* gi = g + (long)i * d;
      float16 dp[JV];
#pragma unroll
      for (int u = 0; u < JV; ++u) dp[u] = 0.0f;
      for (int e = 0; e < DH; ++e) {
        const float16 ge = (float16)(gi[e]);
#pragma unroll
        for (int u = 0; u < JV; ++u) dp[u] = fma(ge, vload16(u, vt + e * KW), dp[u]);
      }
      copy_row(p + (long)i * length, length, row);  // zero past key T - 1 (set below)
      float16 dot = 0.0f;
#pragma unroll
      for (int u = 0; u < JV; ++u) dot = fma(vload16(u, row), dp[u], dot);
      const float sum = horizontal_sum(dot);
      __global float* dsi = ds + (long)i * KW;
#pragma unroll
      for (int u = 0; u < JV; ++u) vstore16(scale * vload16(u, row) * (dp[u] - sum), u, dsi);
      float16 acc[EV];
#pragma unroll
      for (int w = 0; w < EV; ++w) acc[w] = 0.0f;
      for (int j = 0; j < length; ++j) {
        const float16 s = (float16)(dsi[j]);
        __global const float* kj = k + (long)j * ld;
        __global const float* rj = table + table_off + (long)(length - 1 - i + j) * DH;
#pragma unroll
        for (int w = 0; w < EV; ++w)
          acc[w] = fma(s, vload16(w, rj), fma(s, vload16(w, kj), acc[w]));
      }
#pragma unroll
      for (int w = 0; w < EV; ++w) vstore16(acc[w], w, dq + (long)i * ld);
    }
    // Keys two at a time (j0 and j1 = j0 + 1, or j0 again for the last of an odd T), sharing
    // each load of d_out and q.
    for (int j0 = 0; j0 < length; j0 += 2) {
      const int j1 = min(j0 + 1, length - 1);
      float16 av0[EV], ak0[EV], av1[EV], ak1[EV];
#pragma unroll
      for (int w = 0; w < EV; ++w) av0[w] = ak0[w] = av1[w] = ak1[w] = 0.0f;
      for (int i = 0; i < length; ++i) {
        const float16 p0 = (float16)(p[(long)i * length + j0]);
        const float16 p1 = (float16)(p[(long)i * length + j1]);
        const float16 s0 = (float16)(ds[(long)i * KW + j0]);
        const float16 s1 = (float16)(ds[(long)i * KW + j1]);
#pragma unroll
        for (int w = 0; w < EV; ++w) {
          const float16 gw = vload16(w, g + (long)i * d), qw = vload16(w, q + (long)i * ld);
          av0[w] = fma(p0, gw, av0[w]);
          av1[w] = fma(p1, gw, av1[w]);
          ak0[w] = fma(s0, qw, ak0[w]);
          ak1[w] = fma(s1, qw, ak1[w]);
        }
      }
#pragma unroll
      for (int w = 0; w < EV; ++w) {
        vstore16(av0[w], w, dv + (long)j0 * ld);
        vstore16(ak0[w], w, dk + (long)j0 * ld);
        vstore16(av1[w], w, dv + (long)j1 * ld);
        vstore16(ak1[w], w, dk + (long)j1 * ld);
      }
    }
    for (int c = 0; c < width; ++c) {
      float16 ar[EV];
#pragma unroll
      for (int w = 0; w < EV; ++w) ar[w] = vload16(w, dr + c * DH);
      const int i0 = max(0, length - 1 - c), i1 = min(length, width - c);  // 0 <= j < T
      for (int i = i0; i < i1; ++i) {
        const float16 s = (float16)(ds[(long)i * KW + c - (length - 1) + i]);
#pragma unroll
        for (int w = 0; w < EV; ++w) ar[w] = fma(s, vload16(w, q + (long)i * ld), ar[w]);
      }
#pragma unroll
      for (int w = 0; w < EV; ++w) vstore16(ar[w], w, dr + c * DH);
    }
  }
}

// d_table[c * DH + e] += sum over windows b (in order) of partial[b * count + c * DH + e]
// (count = (2T - 1) * DH). One item per element.
__kernel void relative_table_reduce(__global const float* partial, int partial_off,
                                    __global float* d_table, int d_table_off, int batch,
                                    int count) {
  const int x = get_global_id(0);
  if (x >= count) return;
  float sum = 0.0f;
  for (int b = 0; b < batch; ++b) sum += partial[partial_off + (long)b * count + x];
  d_table[d_table_off + x] += sum;
}
