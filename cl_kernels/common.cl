// The prelude of every silk OpenCL program (lib/compute/program_cache.cpp prepends it, after
// the host's constants, e.g. LAYERNORM_EPS from lib/compute/layernorm.h, and the program's own
// #defines). Helpers shared by several kernel files live here, once.
//
// Work-group reductions: each item passes its partial value and every item gets the group's
// total. Any local size works; the tree's order is fixed (halving, the upper half added onto the
// lower), so results are deterministic for a given local size. `scratch` holds one value per
// item and may be reused right after the call (the last barrier protects it). Every item of the
// group must call it.
//
//   float  group_sum(float v, __local float* scratch)
//   float2 group_sum2(float2 v, __local float2* scratch)   two sums in one tree
//   float  group_max(float v, __local float* scratch)
//
// Lane reductions of one float16, halves added (or maxed) onto each other in a fixed order:
//
//   float  horizontal_sum(float16 v)
//   float  horizontal_max(float16 v)

#define GROUP_REDUCE(NAME, TYPE, COMBINE)                                   \
  TYPE NAME(const TYPE value, __local TYPE* scratch) {                      \
    const int lid = get_local_id(0);                                        \
    scratch[lid] = value;                                                   \
    barrier(CLK_LOCAL_MEM_FENCE);                                           \
    for (int active = get_local_size(0); active > 1;) {                     \
      const int upper = (active + 1) / 2;                                   \
      if (lid < active - upper) scratch[lid] = COMBINE(scratch[lid], scratch[lid + upper]); \
      barrier(CLK_LOCAL_MEM_FENCE);                                         \
      active = upper;                                                       \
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

float horizontal_sum(float16 v) {
  const float8 s8 = v.lo + v.hi;
  const float4 s4 = s8.lo + s8.hi;
  const float2 s2 = s4.lo + s4.hi;
  return s2.x + s2.y;
}

float horizontal_max(float16 v) {
  const float8 m8 = fmax(v.lo, v.hi);
  const float4 m4 = fmax(m8.lo, m8.hi);
  const float2 m2 = fmax(m4.lo, m4.hi);
  return fmax(m2.x, m2.y);
}
