// Work-group reductions for the one-group-per-row kernels (lib/row_layout.h), prepended to the
// files that use them (layernorm.cl, attention.cl). The local size must be a power of two; each
// item passes its partial value, and every item gets the group's total. The tree's order is fixed
// (deterministic for a given local size). `scratch` holds one value per item and may be reused
// right after the call (the last barrier protects it).
//
//   float  group_sum(float v, __local float* scratch)
//   float2 group_sum2(float2 v, __local float2* scratch)   two sums in one tree
//   float  group_max(float v, __local float* scratch)

#define GROUP_REDUCE(NAME, TYPE, COMBINE)                                   \
  TYPE NAME(const TYPE value, __local TYPE* scratch) {                      \
    const int lid = get_local_id(0);                                        \
    scratch[lid] = value;                                                   \
    barrier(CLK_LOCAL_MEM_FENCE);                                           \
    for (int stride = get_local_size(0) / 2; stride > 0; stride /= 2) {     \
      if (lid < stride) scratch[lid] = COMBINE(scratch[lid], scratch[lid + stride]); \
      barrier(CLK_LOCAL_MEM_FENCE);                                         \
    }                                                                       \
    const TYPE total = scratch[0];                                          \
    barrier(CLK_LOCAL_MEM_FENCE);                                           \
    return total;                                                           \
  }

#define GROUP_ADD(a, b) ((a) + (b))
GROUP_REDUCE(group_sum, float, GROUP_ADD)
GROUP_REDUCE(group_sum2, float2, GROUP_ADD)
GROUP_REDUCE(group_max, float, fmax)
#undef GROUP_ADD
#undef GROUP_REDUCE
