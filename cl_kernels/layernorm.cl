// LayerNorm over the last dimension: y = (x - mean) * rstd * gain + bias,
// rstd = 1/sqrt(var + LAYERNORM_EPS)
// with the biased variance (as torch.nn.LayerNorm).
//
// Two layouts (lib/compute/row_layout.h), the same arguments:
// - *_forward: one work-item per row with plain loops and no barriers (on PoCL's CPU device
//   every barrier splits a work-group into separate loops, which made per-row work-groups ~100x
//   slower); layernorm_backward_rows: one work-item per block of rows, the input gradient and
//   the first pass of the gain/bias gradient in one pass over dy and x. Loops read 8
//   consecutive floats at a time (vload8 needs only float alignment) into 8 partial sums that
//   are combined in a fixed order, so results are deterministic for any local size.
// - *_group: one work-group per row (for GPUs). Item l of the group's L items reads columns
//   l, l + L, ... (neighbouring items read neighbouring floats: coalesced), and the partial sums
//   meet in group_sum (common.cl, the prelude): deterministic for a given L. The group
//   takes a __local scratch of 2 L floats (the last argument).
// The gain/bias gradient is a two-pass column reduction in both layouts: partial sums over blocks
// of rows into a scratch buffer, then one work-item per column adds the blocks in order (the
// GPU's first pass takes one column per item, the CPU's is layernorm_backward_rows).

float sum8(float8 v) { return ((v.s0 + v.s1) + (v.s2 + v.s3)) + ((v.s4 + v.s5) + (v.s6 + v.s7)); }

// Given a row's sum, finishes LayerNorm of that row: mean, variance (a second read of the row),
// out = (row - mean) * rstd * g + b, and the row's saved mean and rstd.
void normalize_row(__global const float* row, const float sum, const int cols,
                   __global const float* g, __global const float* b, __global float* out,
                   __global float* mean_out, __global float* rstd_out) {
  const int vec_end = cols & ~7;
  const float mean = sum / cols;
  float8 acc = 0.0f;
  for (int c = 0; c < vec_end; c += 8) {
    const float8 d = vload8(0, row + c) - mean;
    acc += d * d;
  }
  float q = sum8(acc);
  for (int c = vec_end; c < cols; ++c) {
    const float d = row[c] - mean;
    q += d * d;
  }
  const float rstd = 1.0f / sqrt(q / cols + LAYERNORM_EPS);
  for (int c = 0; c < vec_end; c += 8) {
    vstore8((vload8(0, row + c) - mean) * rstd * vload8(0, g + c) + vload8(0, b + c), 0, out + c);
  }
  for (int c = vec_end; c < cols; ++c) out[c] = (row[c] - mean) * rstd * g[c] + b[c];
  *mean_out = mean;
  *rstd_out = rstd;
}

// Item r normalises row r of x (rows, cols); writes y and the row's mean and rstd.
__kernel void layernorm_forward(__global const float* x, int x_off, __global const float* gain,
                                int gain_off, __global const float* bias, int bias_off,
                                __global float* y, int y_off, __global float* mean_out,
                                int mean_off, __global float* rstd_out, int rstd_off, int rows,
                                int cols) {
  const int r = get_global_id(0);
  if (r >= rows) return;
  __global const float* row = x + x_off + (size_t)r * cols;
  const int vec_end = cols & ~7;
  float8 acc = 0.0f;
  for (int c = 0; c < vec_end; c += 8) acc += vload8(0, row + c);
  float s = sum8(acc);
  for (int c = vec_end; c < cols; ++c) s += row[c];
  normalize_row(row, s, cols, gain + gain_off, bias + bias_off, y + y_off + (size_t)r * cols,
                mean_out + mean_off + r, rstd_out + rstd_off + r);
}

// The residual stream step of a pre-LN Transformer layer, fused: h = h + bias + residual in place
// (h holds the GEMM x W^T of the Linear before it; residual is skipped when has_residual is 0),
// then y = LayerNorm(h) with the row's mean and rstd saved, as layernorm_forward. One pass writes
// h and sums it; the variance and output passes read h back (the row is in cache).
__kernel void bias_residual_layernorm_forward(
    __global float* h, int h_off, __global const float* lin_bias, int lin_bias_off,
    __global const float* residual, int residual_off, int has_residual, __global const float* gain,
    int gain_off, __global const float* bias, int bias_off, __global float* y, int y_off,
    __global float* mean_out, int mean_off, __global float* rstd_out, int rstd_off, int rows,
    int cols) {
  const int r = get_global_id(0);
  if (r >= rows) return;
  __global float* row = h + h_off + (size_t)r * cols;
  __global const float* lb = lin_bias + lin_bias_off;
  __global const float* res = residual + residual_off + (size_t)r * cols;
  const int vec_end = cols & ~7;
  float8 acc = 0.0f;
  for (int c = 0; c < vec_end; c += 8) {
    float8 v = vload8(0, row + c) + vload8(0, lb + c);
    if (has_residual) v += vload8(0, res + c);
    vstore8(v, 0, row + c);
    acc += v;
  }
  float s = sum8(acc);
  for (int c = vec_end; c < cols; ++c) {
    float v = row[c] + lb[c];
    if (has_residual) v += res[c];
    row[c] = v;
    s += v;
  }
  normalize_row(row, s, cols, gain + gain_off, bias + bias_off, y + y_off + (size_t)r * cols,
                mean_out + mean_off + r, rstd_out + rstd_off + r);
}

// dx (+)= rstd * (g - mean(g) - xhat * mean(g * xhat)), g = dy * gain, xhat = (x - mean) * rstd,
// for one row (the pointers at the row).
void backward_input_row(__global const float* xr, __global const float* ga, const float mean,
                        const float rstd, __global const float* dyr, __global float* dxr,
                        const int cols, const int accumulate) {
  const int vec_end = cols & ~7;
  float8 acc_g = 0.0f, acc_gx = 0.0f;
  for (int c = 0; c < vec_end; c += 8) {
    const float8 g = vload8(0, dyr + c) * vload8(0, ga + c);
    acc_g += g;
    acc_gx += g * ((vload8(0, xr + c) - mean) * rstd);
  }
  float sum_g = sum8(acc_g), sum_gx = sum8(acc_gx);
  for (int c = vec_end; c < cols; ++c) {
    const float g = dyr[c] * ga[c];
    sum_g += g;
    sum_gx += g * ((xr[c] - mean) * rstd);
  }
  const float mean_g = sum_g / cols;
  const float mean_gx = sum_gx / cols;

  for (int c = 0; c < vec_end; c += 8) {
    const float8 g = vload8(0, dyr + c) * vload8(0, ga + c);
    const float8 xhat = (vload8(0, xr + c) - mean) * rstd;
    float8 v = rstd * (g - mean_g - xhat * mean_gx);
    if (accumulate) v += vload8(0, dxr + c);
    vstore8(v, 0, dxr + c);
  }
  for (int c = vec_end; c < cols; ++c) {
    const float g = dyr[c] * ga[c];
    const float xhat = (xr[c] - mean) * rstd;
    const float v = rstd * (g - mean_g - xhat * mean_gx);
    dxr[c] = accumulate ? dxr[c] + v : v;
  }
}

// The whole backward in one pass over dy and x (CPU devices): item blk takes rows
// blk*rows_per_block .. (blk+1)*rows_per_block - 1 in order; for each, the input gradient as
// layernorm_backward_input_group (when write_dx) while the row is in cache, and its dy * xhat
// and dy added, rows in order, to the block's partial sums partial[blk * cols + c] (gain) and
// partial[(blocks + blk) * cols + c] (bias): the first pass of the gain/bias gradient.
__kernel void layernorm_backward_rows(__global const float* x, int x_off,
                                      __global const float* gain, int gain_off,
                                      __global const float* mean_in, int mean_off,
                                      __global const float* rstd_in, int rstd_off,
                                      __global const float* dy, int dy_off, __global float* dx,
                                      int dx_off, int rows, int cols, int accumulate, int write_dx,
                                      __global float* partial, int rows_per_block, int blocks) {
  const int blk = get_global_id(0);
  if (blk >= blocks) return;
  const int r0 = blk * rows_per_block, r1 = min(rows, r0 + rows_per_block);
  __global float* pg = partial + (size_t)blk * cols;
  __global float* pb = partial + (size_t)(blocks + blk) * cols;
  for (int c = 0; c < cols; ++c) pg[c] = pb[c] = 0.0f;
  const int vec_end = cols & ~7;
  for (int r = r0; r < r1; ++r) {
    const float mean = mean_in[mean_off + r], rstd = rstd_in[rstd_off + r];
    __global const float* xr = x + x_off + (size_t)r * cols;
    __global const float* dyr = dy + dy_off + (size_t)r * cols;
    if (write_dx)
      backward_input_row(xr, gain + gain_off, mean, rstd, dyr, dx + dx_off + (size_t)r * cols, cols,
                         accumulate);
    for (int c = 0; c < vec_end; c += 8) {
      const float8 d = vload8(0, dyr + c);
      vstore8(vload8(0, pg + c) + d * ((vload8(0, xr + c) - mean) * rstd), 0, pg + c);
      vstore8(vload8(0, pb + c) + d, 0, pb + c);
    }
    for (int c = vec_end; c < cols; ++c) {
      pg[c] += dyr[c] * ((xr[c] - mean) * rstd);
      pb[c] += dyr[c];
    }
  }
}

// (sum dy * xhat, sum dy) of column c over rows r0 .. r1 - 1, in order (the pointers at their
// tensors' offsets).
float2 column_block_sums(__global const float* x, __global const float* mean,
                         __global const float* rstd, __global const float* dy, const int cols,
                         const int c, const int r0, const int r1) {
  float sg = 0.0f, sb = 0.0f;
  for (int r = r0; r < r1; ++r) {
    const size_t at = (size_t)r * cols + c;
    sg += dy[at] * ((x[at] - mean[r]) * rstd[r]);
    sb += dy[at];
  }
  return (float2)(sg, sb);
}

// Second pass: dgain[c] (+)= sum over blocks of the gain partials in block order, dbias likewise.
// One work-item per column.
__kernel void layernorm_backward_params_final(__global const float* partial, __global float* dgain,
                                              int dgain_off, __global float* dbias, int dbias_off,
                                              int cols, int blocks, int accumulate) {
  const int c = get_global_id(0);
  if (c >= cols) return;
  __global const float* partial_bias = partial + (size_t)blocks * cols;
  float sg = 0.0f, sb = 0.0f;
  for (int blk = 0; blk < blocks; ++blk) {
    sg += partial[(size_t)blk * cols + c];
    sb += partial_bias[(size_t)blk * cols + c];
  }
  dgain[dgain_off + c] = accumulate ? dgain[dgain_off + c] + sg : sg;
  dbias[dbias_off + c] = accumulate ? dbias[dbias_off + c] + sb : sb;
}

// ---------------------------------------------------------------------------------------------
// One work-group per row (GPUs). Row r = get_group_id(0); items stride over its columns.

// As normalize_row, for the group's items: the variance pass, the output and the saved
// statistics (item 0 writes them).
void normalize_row_group(__global const float* row, const float sum, const int cols,
                         __global const float* g, __global const float* b, __global float* out,
                         __global float* mean_out, __global float* rstd_out,
                         __local float* scratch) {
  const int lid = get_local_id(0), step = get_local_size(0);
  const float mean = sum / cols;
  float q = 0.0f;
  for (int c = lid; c < cols; c += step) {
    const float d = row[c] - mean;
    q += d * d;
  }
  const float rstd = 1.0f / sqrt(group_sum(q, scratch) / cols + LAYERNORM_EPS);
  for (int c = lid; c < cols; c += step) out[c] = (row[c] - mean) * rstd * g[c] + b[c];
  if (lid == 0) {
    *mean_out = mean;
    *rstd_out = rstd;
  }
}

__kernel void layernorm_forward_group(__global const float* x, int x_off,
                                      __global const float* gain, int gain_off,
                                      __global const float* bias, int bias_off, __global float* y,
                                      int y_off, __global float* mean_out, int mean_off,
                                      __global float* rstd_out, int rstd_off, int rows, int cols,
                                      __local float* scratch) {
  const int r = get_group_id(0);  // launched with exactly `rows` groups
  const int lid = get_local_id(0), step = get_local_size(0);
  __global const float* row = x + x_off + (size_t)r * cols;
  float s = 0.0f;
  for (int c = lid; c < cols; c += step) s += row[c];
  normalize_row_group(row, group_sum(s, scratch), cols, gain + gain_off, bias + bias_off,
                      y + y_off + (size_t)r * cols, mean_out + mean_off + r,
                      rstd_out + rstd_off + r, scratch);
}

// bias_residual_layernorm_forward with one group per row. Each item writes h at its own columns
// and reads back only those, so no barrier is needed between the passes; the sums are those
// layernorm_forward_group forms on the written h (bitwise the same statistics).
__kernel void bias_residual_layernorm_forward_group(
    __global float* h, int h_off, __global const float* lin_bias, int lin_bias_off,
    __global const float* residual, int residual_off, int has_residual, __global const float* gain,
    int gain_off, __global const float* bias, int bias_off, __global float* y, int y_off,
    __global float* mean_out, int mean_off, __global float* rstd_out, int rstd_off, int rows,
    int cols, __local float* scratch) {
  const int r = get_group_id(0);
  const int lid = get_local_id(0), step = get_local_size(0);
  __global float* row = h + h_off + (size_t)r * cols;
  __global const float* lb = lin_bias + lin_bias_off;
  __global const float* res = residual + residual_off + (size_t)r * cols;
  float s = 0.0f;
  for (int c = lid; c < cols; c += step) {
    float v = row[c] + lb[c];
    if (has_residual) v += res[c];
    row[c] = v;
    s += v;
  }
  normalize_row_group(row, group_sum(s, scratch), cols, gain + gain_off, bias + bias_off,
                      y + y_off + (size_t)r * cols, mean_out + mean_off + r,
                      rstd_out + rstd_off + r, scratch);
}

__kernel void layernorm_backward_input_group(__global const float* x, int x_off,
                                             __global const float* gain, int gain_off,
                                             __global const float* mean_in, int mean_off,
                                             __global const float* rstd_in, int rstd_off,
                                             __global const float* dy, int dy_off,
                                             __global float* dx, int dx_off, int rows, int cols,
                                             int accumulate, __local float* scratch) {
  const int r = get_group_id(0);
  const int lid = get_local_id(0), step = get_local_size(0);
  const float mean = mean_in[mean_off + r];
  const float rstd = rstd_in[rstd_off + r];
  __global const float* xr = x + x_off + (size_t)r * cols;
  __global const float* dyr = dy + dy_off + (size_t)r * cols;
  __global const float* ga = gain + gain_off;
  __global float* dxr = dx + dx_off + (size_t)r * cols;
  float2 sums = 0.0f;  // (sum g, sum g * xhat)
  for (int c = lid; c < cols; c += step) {
    const float g = dyr[c] * ga[c];
    sums += (float2)(g, g * ((xr[c] - mean) * rstd));
  }
  sums = group_sum2(sums, (__local float2*)scratch);
  const float mean_g = sums.x / cols;
  const float mean_gx = sums.y / cols;
  for (int c = lid; c < cols; c += step) {
    const float g = dyr[c] * ga[c];
    const float xhat = (xr[c] - mean) * rstd;
    float v = rstd * (g - mean_g - xhat * mean_gx);
    if (accumulate) v += dxr[c];
    dxr[c] = v;
  }
}

// First pass of dgain = sum_r dy * xhat, dbias = sum_r dy on GPUs: item (c, blk) sums column c
// over rows blk*rows_per_block .. (blk+1)*rows_per_block - 1 in order (dimension 0 = column, so
// neighbouring items read neighbouring floats of each row); the partial layout of
// layernorm_backward_rows.
__kernel void layernorm_backward_params_partial_group(__global const float* x, int x_off,
                                                      __global const float* mean_in, int mean_off,
                                                      __global const float* rstd_in, int rstd_off,
                                                      __global const float* dy, int dy_off,
                                                      __global float* partial, int rows, int cols,
                                                      int rows_per_block, int blocks) {
  const int c = get_global_id(0);
  const int blk = get_global_id(1);
  if (c >= cols || blk >= blocks) return;
  const int r0 = blk * rows_per_block;
  const float2 s = column_block_sums(x + x_off, mean_in + mean_off, rstd_in + rstd_off, dy + dy_off,
                                     cols, c, r0, min(rows, r0 + rows_per_block));
  partial[(size_t)blk * cols + c] = s.x;
  partial[(size_t)(blocks + blk) * cols + c] = s.y;
}
