// Multi-head self-attention with a learned relative-position table (TST / SILK).
//
// Layouts (row-major, float):
//   rows  (B*T, parts*d)      column = part*d + head*d_head + e   (qkv: part 0 = q, 1 = k, 2 = v)
//   heads (parts, B*H, T, d_head)                                 (one contiguous block per part)
//   scores / probabilities  (B*H*T, T)    row r = (b*H + h)*T + i, column j
//   relative logits         (B*H*T, 2T-1) column c <-> p = c - (T-1), so logit(i,j) uses c =
//   j-i+T-1 table R                 (2T-1, d_head)

// rows <-> heads: one work-item per (row, part, head) copies d_head contiguous floats; the index
// is split with 32-bit arithmetic once per item, not per element.
// The offset of the (row, part, head) slice in the heads layout.
size_t heads_slice_offset(const int item, const int batch, const int length, const int num_heads,
                          const int d_head, const int parts) {
  const int head = item % num_heads;
  const int part = (item / num_heads) % parts;
  const int row = item / (num_heads * parts);
  const int b = row / length;
  const int i = row - b * length;
  const size_t part_size = (size_t)batch * num_heads * length * d_head;
  return part * part_size + ((size_t)(b * num_heads + head) * length + i) * d_head;
}

__kernel void rows_to_heads(__global const float* rows, const int rows_offset,
                            __global float* heads, const int heads_offset, const int batch,
                            const int length, const int num_heads, const int d_head,
                            const int parts) {
  const int item = get_global_id(0);
  if (item >= batch * length * parts * num_heads) return;
  __global const float* src = rows + rows_offset + (size_t)item * d_head;
  __global float* dst =
      heads + heads_offset + heads_slice_offset(item, batch, length, num_heads, d_head, parts);
  for (int e = 0; e < d_head; ++e) dst[e] = src[e];
}

// heads -> rows (the inverse permutation).
__kernel void heads_to_rows(__global const float* heads, const int heads_offset,
                            __global float* rows, const int rows_offset, const int batch,
                            const int length, const int num_heads, const int d_head,
                            const int parts) {
  const int item = get_global_id(0);
  if (item >= batch * length * parts * num_heads) return;
  __global const float* src =
      heads + heads_offset + heads_slice_offset(item, batch, length, num_heads, d_head, parts);
  __global float* dst = rows + rows_offset + (size_t)item * d_head;
  for (int e = 0; e < d_head; ++e) dst[e] = src[e];
}

// In place: scores (q.k) become probabilities softmax_j((q.k + QR[i, j-i+T-1]) * scale).
// One work-item per query row; fixed summation order (deterministic). The row is walked 16 keys
// at a time so that exp runs on float16 vectors (the device library's vector exp: measured 3.4
// ms -> see docs/performance.md, for 20992 rows of 41 keys), the rest of the row key by key.
__kernel void relative_softmax_forward(__global float* scores, const int scores_offset,
                                       __global const float* relative, const int relative_offset,
                                       const int rows, const int length, const float scale) {
  scores += scores_offset;
  relative += relative_offset;
  const int r = get_global_id(0);
  if (r >= rows) return;
  const int i = r % length;
  const int width = 2 * length - 1;
  __global float* s = scores + (size_t)r * length;
  __global const float* q_r = relative + (size_t)r * width + (length - 1 - i);
  const int vectors = length / 16, tail = vectors * 16;
  float16 max16 = (float16)(-INFINITY);
  for (int v = 0; v < vectors; ++v) {
    const float16 z = (vload16(v, s) + vload16(v, q_r)) * scale;
    vstore16(z, v, s);
    max16 = fmax(max16, z);
  }
  float row_max = -INFINITY;
  for (int j = tail; j < length; ++j) {
    const float z = (s[j] + q_r[j]) * scale;
    s[j] = z;
    row_max = fmax(row_max, z);
  }
  float8 m8 = fmax(max16.lo, max16.hi);
  float4 m4 = fmax(m8.lo, m8.hi);
  float2 m2 = fmax(m4.lo, m4.hi);
  row_max = fmax(row_max, fmax(m2.x, m2.y));
  float16 sum16 = 0.0f;
  for (int v = 0; v < vectors; ++v) {
    const float16 e = exp(vload16(v, s) - row_max);
    vstore16(e, v, s);
    sum16 += e;
  }
  float8 s8 = sum16.lo + sum16.hi;
  float4 s4 = s8.lo + s8.hi;
  float2 s2 = s4.lo + s4.hi;
  float sum = s2.x + s2.y;
  for (int j = tail; j < length; ++j) {
    const float e = exp(s[j] - row_max);
    s[j] = e;
    sum += e;
  }
  const float inv = 1.0f / sum;
  for (int v = 0; v < vectors; ++v) vstore16(vload16(v, s) * inv, v, s);
  for (int j = tail; j < length; ++j) s[j] *= inv;
}

// In place: d_probs becomes d_z, the gradient of the unscaled logit q.k + q.R:
//   d_z = scale * P * (dP - sum_j P dP);
// and d_relative[r, c] = d_z[r, c + i - (T-1)] (zero where that key is outside 0..T-1).
__kernel void relative_softmax_backward(__global float* d_probs, const int d_probs_offset,
                                        __global const float* probs, const int probs_offset,
                                        __global float* d_relative, const int d_relative_offset,
                                        const int rows, const int length, const float scale) {
  d_probs += d_probs_offset;
  probs += probs_offset;
  d_relative += d_relative_offset;
  const int r = get_global_id(0);
  if (r >= rows) return;
  const int i = r % length;
  const int width = 2 * length - 1;
  __global float* g = d_probs + (size_t)r * length;
  __global const float* p = probs + (size_t)r * length;
  float dot = 0.0f;
  for (int j = 0; j < length; ++j) dot += p[j] * g[j];
  for (int j = 0; j < length; ++j) g[j] = scale * p[j] * (g[j] - dot);
  __global float* d_rel = d_relative + (size_t)r * width;
  const int shift = i - (length - 1);  // j = c + shift
  for (int c = 0; c < width; ++c) {
    const int j = c + shift;
    d_rel[c] = (j >= 0 && j < length) ? g[j] : 0.0f;
  }
}

// The two softmax kernels above with one work-group per query row (for GPUs; lib/compute/row_layout.h):
// item l of the group's L items handles keys j = l, l + L, ... (coalesced), and the row's max
// and sums meet in group_max / group_sum (common.cl, the prelude; deterministic for a given
// L). `scratch`: L floats at least.
__kernel void relative_softmax_forward_group(__global float* scores, const int scores_offset,
                                             __global const float* relative,
                                             const int relative_offset, const int rows,
                                             const int length, const float scale,
                                             __local float* scratch) {
  const int r = get_group_id(0);  // launched with exactly `rows` groups
  const int lid = get_local_id(0), step = get_local_size(0);
  const int i = r % length;
  const int width = 2 * length - 1;
  __global float* s = scores + scores_offset + (size_t)r * length;
  __global const float* q_r = relative + relative_offset + (size_t)r * width + (length - 1 - i);
  float row_max = -INFINITY;
  for (int j = lid; j < length; j += step) {
    const float z = (s[j] + q_r[j]) * scale;
    s[j] = z;
    row_max = fmax(row_max, z);
  }
  row_max = group_max(row_max, scratch);
  float sum = 0.0f;
  for (int j = lid; j < length; j += step) {
    const float e = exp(s[j] - row_max);
    s[j] = e;
    sum += e;
  }
  const float inv = 1.0f / group_sum(sum, scratch);
  for (int j = lid; j < length; j += step) s[j] *= inv;
}

// Key j of the row is column c = j - shift of d_relative: the item that handles column c is the
// only one to read and write d_probs[j], after the group's dot product (whose barriers order
// every item's reads of d_probs before any write).
__kernel void relative_softmax_backward_group(__global float* d_probs, const int d_probs_offset,
                                              __global const float* probs,
                                              const int probs_offset, __global float* d_relative,
                                              const int d_relative_offset, const int rows,
                                              const int length, const float scale,
                                              __local float* scratch) {
  const int r = get_group_id(0);
  const int lid = get_local_id(0), step = get_local_size(0);
  const int i = r % length;
  const int width = 2 * length - 1;
  __global float* g = d_probs + d_probs_offset + (size_t)r * length;
  __global const float* p = probs + probs_offset + (size_t)r * length;
  float dot = 0.0f;
  for (int j = lid; j < length; j += step) dot += p[j] * g[j];
  dot = group_sum(dot, scratch);
  __global float* d_rel = d_relative + d_relative_offset + (size_t)r * width;
  const int shift = i - (length - 1);  // j = c + shift
  for (int c = lid; c < width; c += step) {
    const int j = c + shift;
    float v = 0.0f;
    if (j >= 0 && j < length) {
      v = scale * p[j] * (g[j] - dot);
      g[j] = v;
    }
    d_rel[c] = v;
  }
}

// Relative-position MLP, first layer and PReLU: for row c (p = c - (T-1)) and unit u,
//   pre[c,u] = w1[u] * p + b1[u],  hidden[c,u] = pre > 0 ? pre : slope * pre.
__kernel void relpos_hidden_forward(__global const float* w1, const int w1_offset,
                                    __global const float* b1, const int b1_offset,
                                    __global const float* slope, const int slope_offset,
                                    __global float* pre, const int pre_offset,
                                    __global float* hidden, const int hidden_offset,
                                    const int length, const int d_head) {
  w1 += w1_offset;
  b1 += b1_offset;
  slope += slope_offset;
  pre += pre_offset;
  hidden += hidden_offset;
  const int gid = get_global_id(0);
  const int width = 2 * length - 1;
  if (gid >= width * d_head) return;
  const int c = gid / d_head;
  const int u = gid % d_head;
  const float p = (float)(c - (length - 1));
  const float z = w1[u] * p + b1[u];
  pre[gid] = z;
  hidden[gid] = z > 0.0f ? z : slope[0] * z;
}

// Backward of the first layer and PReLU, given d_hidden (2T-1, d_head). Writes (or, with
// accumulate, adds into) d_w1, d_b1: one work-item per unit u, summing over the 2T-1 rows in order.
__kernel void relpos_hidden_backward(__global const float* d_hidden, const int d_hidden_offset,
                                     __global const float* pre, const int pre_offset,
                                     __global const float* slope, const int slope_offset,
                                     __global float* d_w1, const int d_w1_offset,
                                     __global float* d_b1, const int d_b1_offset, const int length,
                                     const int d_head, const int accumulate) {
  d_hidden += d_hidden_offset;
  pre += pre_offset;
  slope += slope_offset;
  d_w1 += d_w1_offset;
  d_b1 += d_b1_offset;
  const int u = get_global_id(0);
  if (u >= d_head) return;
  const int width = 2 * length - 1;
  const float a = slope[0];
  float gw = 0.0f, gb = 0.0f;
  for (int c = 0; c < width; ++c) {
    const float z = pre[c * d_head + u];
    const float dz = d_hidden[c * d_head + u] * (z > 0.0f ? 1.0f : a);
    gw += dz * (float)(c - (length - 1));
    gb += dz;
  }
  d_w1[u] = (accumulate ? d_w1[u] : 0.0f) + gw;
  d_b1[u] = (accumulate ? d_b1[u] : 0.0f) + gb;
}

// d_slope (+)= sum over all (c,u) with pre <= 0 of d_hidden * pre; d_b2[u] (+)= sum_c d_table[c,u].
// One work-group of RELPOS_GROUP items (prepended by lib/compute/attention.cpp); fixed reduction
// tree (deterministic).
#ifndef RELPOS_GROUP
#error "RELPOS_GROUP must be defined"
#endif
__kernel __attribute__((reqd_work_group_size(RELPOS_GROUP, 1, 1))) void relpos_reduce_backward(
    __global const float* d_hidden, const int d_hidden_offset, __global const float* pre,
    const int pre_offset, __global const float* d_table, const int d_table_offset,
    __global float* d_slope, const int d_slope_offset, __global float* d_b2, const int d_b2_offset,
    const int length, const int d_head, const int accumulate) {
  d_hidden += d_hidden_offset;
  pre += pre_offset;
  d_table += d_table_offset;
  d_slope += d_slope_offset;
  d_b2 += d_b2_offset;
  __local float partial[RELPOS_GROUP];
  const int lid = get_local_id(0);
  const int count = (2 * length - 1) * d_head;
  float acc = 0.0f;
  for (int k = lid; k < count; k += RELPOS_GROUP) {
    const float z = pre[k];
    if (z <= 0.0f) acc += d_hidden[k] * z;
  }
  const float group_total = group_sum(acc, partial);
  if (lid == 0) d_slope[0] = (accumulate ? d_slope[0] : 0.0f) + group_total;
  const int width = 2 * length - 1;
  for (int u = lid; u < d_head; u += RELPOS_GROUP) {
    float g = 0.0f;
    for (int c = 0; c < width; ++c) g += d_table[c * d_head + u];
    d_b2[u] = (accumulate ? d_b2[u] : 0.0f) + g;
  }
}

// table[c, :] = bias (broadcast), before the GEMM adds hidden * W2^T.
__kernel void broadcast_rows(__global const float* bias, const int bias_offset, __global float* out,
                             const int out_offset, const int rows, const int cols) {
  bias += bias_offset;
  out += out_offset;
  const int gid = get_global_id(0);
  if (gid >= rows * cols) return;
  out[gid] = bias[gid % cols];
}
