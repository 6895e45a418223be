// Dropout (lib/compute/dropout.h): a counter-based keep test, so no mask is stored. The host
// passes the site's key, the drop threshold (a 32-bit draw below it drops the element), the
// scale 1 / (1 - p) and the first row of the step's batch that these rows are. One work-item per
// element.

ulong mix_bits(ulong z) {
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9UL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBUL;
  return z ^ (z >> 31);
}

bool dropout_keeps(ulong key, ulong index, uint threshold) {
  return (uint)(mix_bits(key + (index + 1) * 0x9E3779B97F4A7C15UL) >> 32) >= threshold;
}

// x = keep ? (x + bias) * scale : 0, in place; x (rows, cols), bias (cols).
__kernel void bias_dropout_forward(__global float* x, int x_off, __global const float* bias,
                                   int bias_off, int n, int cols, ulong key, long first_row,
                                   uint threshold, float scale) {
  const int i = get_global_id(0);
  if (i >= n) return;
  const int c = i % cols;
  const ulong index = (ulong)(first_row * cols) + (ulong)i;
  x[x_off + i] = dropout_keeps(key, index, threshold) ? (x[x_off + i] + bias[bias_off + c]) * scale
                                                       : 0.0f;
}

// dx = keep ? dy * scale : 0 (dx may alias dy).
__kernel void dropout_backward(__global const float* dy, int dy_off, __global float* dx,
                               int dx_off, int n, int cols, ulong key, long first_row,
                               uint threshold, float scale) {
  const int i = get_global_id(0);
  if (i >= n) return;
  const ulong index = (ulong)(first_row * cols) + (ulong)i;
  dx[dx_off + i] = dropout_keeps(key, index, threshold) ? dy[dy_off + i] * scale : 0.0f;
}
