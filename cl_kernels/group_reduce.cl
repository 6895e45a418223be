// Work-group reductions for the one-group-per-row kernels (lib/row_layout.h), prepended to the
// files that use them (layernorm.cl, attention.cl). The local size must be a power of two; each
// item passes its partial value, and every item gets the group's total. The tree's order is fixed
// (deterministic for a given local size). `scratch` holds one value per item and may be reused
// right after the call (the last barrier protects it).

float group_sum(const float value, __local float* scratch) {
  const int lid = get_local_id(0);
  scratch[lid] = value;
  barrier(CLK_LOCAL_MEM_FENCE);
  for (int stride = get_local_size(0) / 2; stride > 0; stride /= 2) {
    if (lid < stride) scratch[lid] += scratch[lid + stride];
    barrier(CLK_LOCAL_MEM_FENCE);
  }
  const float total = scratch[0];
  barrier(CLK_LOCAL_MEM_FENCE);
  return total;
}

// Two sums at once (one tree, half the barriers); scratch holds 2 floats per item.
float2 group_sum2(const float2 value, __local float2* scratch) {
  const int lid = get_local_id(0);
  scratch[lid] = value;
  barrier(CLK_LOCAL_MEM_FENCE);
  for (int stride = get_local_size(0) / 2; stride > 0; stride /= 2) {
    if (lid < stride) scratch[lid] += scratch[lid + stride];
    barrier(CLK_LOCAL_MEM_FENCE);
  }
  const float2 total = scratch[0];
  barrier(CLK_LOCAL_MEM_FENCE);
  return total;
}

float group_max(const float value, __local float* scratch) {
  const int lid = get_local_id(0);
  scratch[lid] = value;
  barrier(CLK_LOCAL_MEM_FENCE);
  for (int stride = get_local_size(0) / 2; stride > 0; stride /= 2) {
    if (lid < stride) scratch[lid] = fmax(scratch[lid], scratch[lid + stride]);
    barrier(CLK_LOCAL_MEM_FENCE);
  }
  const float total = scratch[0];
  barrier(CLK_LOCAL_MEM_FENCE);
  return total;
}
