// The device's float FMA peak, for `silk bench` (lib/eval/speed_bench.cpp): each item runs
// `iterations` rounds of PEAK_CHAINS independent float16 multiply-adds that touch no memory (a
// register-only loop, as many chains as keep AVX-512's FMA units busy through their latency),
// then writes one sum so that the loop is not optimised away. FLOPs: items x iterations x
// PEAK_CHAINS x 16 x 2. PEAK_CHAINS is prepended by the host.
#ifndef PEAK_CHAINS
#error "PEAK_CHAINS must be defined (prepended by lib/eval/speed_bench.cpp)"
#endif

__kernel void fma_peak(int iterations, float scale, float shift, __global float* out) {
  const int item = get_global_id(0);
  float16 acc[PEAK_CHAINS];
#pragma unroll
  for (int c = 0; c < PEAK_CHAINS; ++c) acc[c] = (float16)(1e-3f * (item + c));
  const float16 s = (float16)scale, t = (float16)shift;
  for (int i = 0; i < iterations; ++i) {
#pragma unroll
    for (int c = 0; c < PEAK_CHAINS; ++c) acc[c] = fma(acc[c], s, t);
  }
  float16 sum = acc[0];
#pragma unroll
  for (int c = 1; c < PEAK_CHAINS; ++c) sum += acc[c];
  out[item] = sum.s0 + sum.s1 + sum.s2 + sum.s3 + sum.s4 + sum.s5 + sum.s6 + sum.s7 + sum.s8 +
              sum.s9 + sum.sa + sum.sb + sum.sc + sum.sd + sum.se + sum.sf;
}
