// L1 loss: loss = sum_i w_i |p_i - t_i| * inv_norm (w_i = 1 without weights), and its gradient
// dp_i = w_i sign(p_i - t_i) * inv_norm (sign(0) = 0, as torch).

// Launched as ONE work-group (any local size, deterministic for a given one).
__kernel void l1_forward(__global const float* p, int p_off, __global const float* t, int t_off,
                         __global const float* w, int w_off, int has_weight, int n, float inv_norm,
                         __global float* loss, int loss_off, __local float* scratch) {
  const int lid = get_local_id(0);
  float s = 0.0f;
  for (int i = lid; i < n; i += get_local_size(0)) {
    const float d = fabs(p[p_off + i] - t[t_off + i]);
    s += has_weight ? w[w_off + i] * d : d;
  }
  const float group_total = group_sum(s, scratch);
  if (lid == 0) loss[loss_off] = group_total * inv_norm;
}

__kernel void l1_backward(__global const float* p, int p_off, __global const float* t, int t_off,
                          __global const float* w, int w_off, int has_weight, int n, float scale,
                          __global float* dp, int dp_off) {
  const int i = get_global_id(0);
  if (i >= n) return;
  const float d = p[p_off + i] - t[t_off + i];
  const float s = d > 0.0f ? scale : (d < 0.0f ? -scale : 0.0f);
  dp[dp_off + i] = has_weight ? w[w_off + i] * s : s;
}
