// The attention of one layer fused into one item per window and head, for CPU OpenCL devices
// (lib/compute/attention.cpp chooses it with the `cpu` GEMM backend). The same function as the
// products and softmax kernels of attention.cl (see there for the layouts), without their
// intermediate tensors: an item reads its head's q, k and v where the qkv Linear wrote them
// (rows (b*T + t), columns part*d + h*DH + e), keeps a T x T block in cache, and writes the
// output (or, backward, d_qkv) in the row layout, so that no head permutation and no relative
// logits (T x (2T-1) per row) go through memory, and only the T x T relative terms the softmax
// uses are computed.
//
// Specialised by prepended #defines: DH (d_head, a multiple of 16) and JV (float16 vectors per
// row of keys: T <= 16 * JV).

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

float horizontal_max(float16 v) {
  const float8 m8 = fmax(v.lo, v.hi);
  const float4 m4 = fmax(m8.lo, m8.hi);
  const float2 m2 = fmax(m4.lo, m4.hi);
  return fmax(m2.x, m2.y);
}

float horizontal_sum(float16 v) {
  const float8 s8 = v.lo + v.hi;
  const float4 s4 = s8.lo + s8.hi;
  const float2 s2 = s4.lo + s4.hi;
  return s2.x + s2.y;
}

// Item b * heads + h: probs rows (b*H + h)*T + i (the layout of attention.cl) and out rows
// b*T + i, columns h*DH .. h*DH + DH - 1.
//   probs(i, j) = softmax_j((q_i . k_j + q_i . R[j - i + T - 1]) * scale)
//   out_i = sum_j probs(i, j) v_j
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
  // transposed, kt[e * KW + j] (zero past key T - 1), and one row of probabilities.
  __global float* kt = scratch + scratch_off + (long)item * (DH + 1) * KW;
  __global float* row = kt + DH * KW;
  for (int e = 0; e < DH; ++e)
    for (int j = 0; j < KW; ++j) kt[e * KW + j] = j < length ? k[(long)j * ld + e] : 0.0f;
  const int16 lane = (int16)(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  for (int i = 0; i < length; ++i) {
    __global const float* qi = q + (long)i * ld;
    __global const float* ri = rt + rt_off + (length - 1 - i);
    float16 z[JV];
#pragma unroll
    for (int u = 0; u < JV; ++u) z[u] = 0.0f;
    for (int e = 0; e < DH; ++e) {
      const float16 qe = (float16)(qi[e]);
#pragma unroll
      for (int u = 0; u < JV; ++u)
        // Two FMAs, not one of a sum: each loaded vector goes straight into an FMA (the sum of
        // two loads made PoCL split both into 2-float pieces).
        z[u] = fma(qe, vload16(u, ri + e * rtw), fma(qe, vload16(u, kt + e * KW), z[u]));
    }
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
    __global float* pi = p + (long)i * length;
    for (int j = 0; j < length; ++j) pi[j] = row[j];
    float16 acc[EV];
#pragma unroll
    for (int w = 0; w < EV; ++w) acc[w] = 0.0f;
    for (int j = 0; j < length; ++j) {
      const float16 pj = (float16)(row[j]);
#pragma unroll
      for (int w = 0; w < EV; ++w) acc[w] = fma(pj, vload16(w, v + (long)j * ld), acc[w]);
    }
#pragma unroll
    for (int w = 0; w < EV; ++w) vstore16(acc[w], w, o + (long)i * d);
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
    for (int e = 0; e < DH; ++e)
      for (int j = 0; j < KW; ++j) vt[e * KW + j] = j < length ? v[(long)j * ld + e] : 0.0f;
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
      for (int j = 0; j < KW; ++j) row[j] = j < length ? p[(long)i * length + j] : 0.0f;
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
    for (int j = 0; j < length; ++j) {
      float16 av[EV], ak[EV];
#pragma unroll
      for (int w = 0; w < EV; ++w) av[w] = ak[w] = 0.0f;
      for (int i = 0; i < length; ++i) {
        const float16 pij = (float16)(p[(long)i * length + j]);
        const float16 sij = (float16)(ds[(long)i * KW + j]);
#pragma unroll
        for (int w = 0; w < EV; ++w) {
          av[w] = fma(pij, vload16(w, g + (long)i * d), av[w]);
          ak[w] = fma(sij, vload16(w, q + (long)i * ld), ak[w]);
        }
      }
#pragma unroll
      for (int w = 0; w < EV; ++w) {
        vstore16(av[w], w, dv + (long)j * ld);
        vstore16(ak[w], w, dk + (long)j * ld);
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
