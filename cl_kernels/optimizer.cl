// AdamW (torch.optim.AdamW arithmetic) with global gradient-norm clipping, over a list of
// parameter segments that share one value buffer and one gradient buffer.
//
// A launch covers `total` elements: the concatenation of `segments` segments. Segment s holds
// elements [starts[s], starts[s+1]) of the concatenation (starts has segments+1 entries); its
// values start at value_offsets[s] of `values`, its gradients at grad_offsets[s] of `grads`,
// and its Adam moments at state_offset + starts[s] of `m` / `v`. decays[s] is 1 for tensors
// that get weight decay (weight matrices), 0 otherwise.

// Prepended by lib/compute/optimizer.cpp: SUMSQ_GROUP, the work-group size of the sums of
// squares, and ADAMW_CHUNK, the elements per work-item of adamw_step.
#if !defined(SUMSQ_GROUP) || !defined(ADAMW_CHUNK)
#error "SUMSQ_GROUP and ADAMW_CHUNK must be defined"
#endif

inline uint FindSegment(__global const uint* starts, const uint segments, const uint k) {
  uint lo = 0, hi = segments;  // starts[lo] <= k < starts[hi]
  while (hi - lo > 1) {
    const uint mid = (lo + hi) / 2;
    if (starts[mid] <= k)
      lo = mid;
    else
      hi = mid;
  }
  return lo;
}

// partials[partial_offset + group] = sum of squares of this group's share of the gradients.
// Launch with a fixed number of groups of SUMSQ_GROUP items (deterministic order).
__kernel __attribute__((reqd_work_group_size(SUMSQ_GROUP, 1, 1))) void sum_squares_partial(
    __global const float* grads, __global const uint* starts, __global const uint* grad_offsets,
    const uint segments, const uint total, __global float* partials, const uint partial_offset) {
  __local float scratch[SUMSQ_GROUP];
  const uint lid = get_local_id(0);
  // Item i sums the contiguous elements [i * per_item, (i + 1) * per_item), walking the segments
  // (one search per item, not per element).
  const uint per_item = (total + get_global_size(0) - 1) / get_global_size(0);
  const uint k0 = get_global_id(0) * per_item, k1 = min(total, k0 + per_item);
  // Segment by segment, 16 elements at a time (a vector FMA, not one scalar step per element),
  // then the rest of the segment one by one.
  float16 acc16 = 0.0f;
  float acc = 0.0f;
  if (k0 < k1) {
    uint s = FindSegment(starts, segments, k0);
    for (uint k = k0; k < k1;) {
      while (k >= starts[s + 1]) ++s;
      const uint end = min(k1, starts[s + 1]);
      __global const float* g = grads + grad_offsets[s] + (k - starts[s]);
      const uint n = end - k, vectors = n / 16;
      for (uint v = 0; v < vectors; ++v) {
        const float16 x = vload16(v, g);
        acc16 = fma(x, x, acc16);
      }
      for (uint i = vectors * 16; i < n; ++i) acc += g[i] * g[i];
      k = end;
    }
  }
  acc += horizontal_sum(acc16);
  const float group_total = group_sum(acc, scratch);
  if (lid == 0) partials[partial_offset + get_group_id(0)] = group_total;
}

// result[0] = sum of partials[0..count); one group of SUMSQ_GROUP items.
__kernel __attribute__((reqd_work_group_size(SUMSQ_GROUP, 1, 1))) void sum_partials(
    __global const float* partials, const uint count, __global float* result) {
  __local float scratch[SUMSQ_GROUP];
  const uint lid = get_local_id(0);
  float acc = 0.0f;
  for (uint k = lid; k < count; k += SUMSQ_GROUP) acc += partials[k];
  const float group_total = group_sum(acc, scratch);
  if (lid == 0) result[0] = group_total;
}

// One AdamW step. The gradient is scaled by min(1, max_norm / (sqrt(sum_sq[0]) + 1e-6)) when
// max_norm > 0 (torch.nn.utils.clip_grad_norm_), read on the device: no host round trip.
//   p *= 1 - lr * weight_decay            (decayed segments only)
//   m += (1 - beta1) * (g - m);  v = beta2 * v + (1 - beta2) * g * g
//   p -= step_size * m / (sqrt(v) / bias2_sqrt + eps)   with step_size = lr / (1 - beta1^t)
__kernel void adamw_step(__global float* values, __global const float* grads, __global float* m,
                         __global float* v, __global const uint* starts,
                         __global const uint* value_offsets, __global const uint* grad_offsets,
                         __global const uchar* decays, const uint segments, const uint total,
                         const uint state_offset, __global const float* sum_sq,
                         const float max_norm, const float beta1, const float beta2,
                         const float eps, const float decay_factor, const float step_size,
                         const float bias2_sqrt) {
  // Item i updates elements [ADAMW_CHUNK i, ADAMW_CHUNK (i + 1)), segment by segment: 16
  // elements at a time (the same arithmetic on float16 vectors), then the segment's rest one by
  // one.
  const uint k0 = get_global_id(0) * ADAMW_CHUNK;
  if (k0 >= total) return;
  const uint k1 = min(total, k0 + ADAMW_CHUNK);
  float clip = 1.0f;
  if (max_norm > 0.0f) clip = fmin(1.0f, max_norm / (sqrt(sum_sq[0]) + 1e-6f));
  uint s = FindSegment(starts, segments, k0);
  for (uint k = k0; k < k1;) {
    while (k >= starts[s + 1]) ++s;
    const uint end = min(k1, starts[s + 1]), n = end - k, local_index = k - starts[s];
    __global const float* gs = grads + grad_offsets[s] + local_index;
    __global float* ps = values + value_offsets[s] + local_index;
    __global float* ms = m + state_offset + k;
    __global float* vs = v + state_offset + k;
    const float decay = decays[s] ? decay_factor : 1.0f;
    const uint vectors = n / 16;
    for (uint u = 0; u < vectors; ++u) {
      const float16 g = vload16(u, gs) * clip;
      float16 mk = vload16(u, ms);
      mk += (1.0f - beta1) * (g - mk);
      const float16 vk = beta2 * vload16(u, vs) + (1.0f - beta2) * g * g;
      vstore16(mk, u, ms);
      vstore16(vk, u, vs);
      const float16 p = vload16(u, ps) * decay;
      vstore16(p - step_size * mk / (sqrt(vk) / bias2_sqrt + eps), u, ps);
    }
    for (uint i = vectors * 16; i < n; ++i) {
      const float g = gs[i] * clip;
      float mk = ms[i];
      mk += (1.0f - beta1) * (g - mk);
      const float vk = beta2 * vs[i] + (1.0f - beta2) * g * g;
      ms[i] = mk;
      vs[i] = vk;
      const float p = ps[i] * decay;
      ps[i] = p - step_size * mk / (sqrt(vk) / bias2_sqrt + eps);
    }
    k = end;
  }
}
