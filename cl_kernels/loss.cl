// L1 loss: loss = sum_i w_i |p_i - t_i| * inv_norm (w_i = 1 without weights), and its gradient
// dp_i = w_i sign(p_i - t_i) * inv_norm (sign(0) = 0, as torch).

// Pass 1 of the loss: group g sums |p - t| (times w) over its contiguous share of the n elements
// into partials[g]. Many groups, so that every core works (one group summing everything ran on
// one core: 7.6 ms of a 366 ms small training step). The partition depends on n and the group
// count only, so the sum is the same in every run.
__kernel void l1_forward_partial(__global const float* p, int p_off, __global const float* t,
                                 int t_off, __global const float* w, int w_off, int has_weight,
                                 int n, __global float* partials, __local float* scratch) {
  const int lid = get_local_id(0), group = get_group_id(0);
  const int per_group = (n + get_num_groups(0) - 1) / get_num_groups(0);
  const int begin = group * per_group, end = min(n, begin + per_group);
  float s = 0.0f;
  for (int i = begin + lid; i < end; i += get_local_size(0)) {
    const float d = fabs(p[p_off + i] - t[t_off + i]);
    s += has_weight ? w[w_off + i] * d : d;
  }
  const float group_total = group_sum(s, scratch);
  if (lid == 0) partials[group] = group_total;
}

// Pass 2: loss = (sum of the `count` partials) * inv_norm, one group.
__kernel void l1_forward_final(__global const float* partials, int count, float inv_norm,
                               __global float* loss, int loss_off, __local float* scratch) {
  const int lid = get_local_id(0);
  float s = 0.0f;
  for (int i = lid; i < count; i += get_local_size(0)) s += partials[i];
  const float total = group_sum(s, scratch);
  if (lid == 0) loss[loss_off] = total * inv_norm;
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
