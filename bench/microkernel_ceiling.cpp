// The ceiling of silk's GEMM register block on this CPU, outside PoCL: the same 12 x 32 block
// (24 float16 accumulators, one broadcast of A and two vectors of B per k step) written with
// AVX-512 intrinsics and compiled by the host compiler (-O3 -march=native), 2 OpenMP threads by
// default. Prints GFLOP/s for A packed in 12-row panels (12 consecutive floats per k step) and
// for a row-major A read in place, each with the B panel in L1 and A in L2 (`rows` rows), best
// of 7, beside a register-only FMA loop. Not part of silk: docs/performance.md, "What PyPI's
// torch sets", compares it with silk's kernels and MKL's.
//
//   build/bench/microkernel_ceiling [k (256)] [rows (1200)]

#include <omp.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <vector>

#ifdef __AVX512F__
#include <immintrin.h>

namespace {

constexpr int kMr = 12, kNr = 32;

// C (12 x 32) = A (12 rows: a + r * a_row + kk * a_k) x B (k x 32, contiguous).
void Block(const float* a, long a_row, long a_k, const float* b, int k, float* c) {
  __m512 acc[kMr][2];
  for (auto& row : acc) row[0] = row[1] = _mm512_setzero_ps();
  for (int kk = 0; kk < k; ++kk) {
    const __m512 b0 = _mm512_loadu_ps(b + kk * kNr), b1 = _mm512_loadu_ps(b + kk * kNr + 16);
#pragma GCC unroll 12
    for (int r = 0; r < kMr; ++r) {
      const __m512 av = _mm512_set1_ps(a[r * a_row + kk * a_k]);
      acc[r][0] = _mm512_fmadd_ps(av, b0, acc[r][0]);
      acc[r][1] = _mm512_fmadd_ps(av, b1, acc[r][1]);
    }
  }
  for (int r = 0; r < kMr; ++r) {
    _mm512_storeu_ps(c + r * kNr, acc[r][0]);
    _mm512_storeu_ps(c + r * kNr + 16, acc[r][1]);
  }
}

// Best GFLOP/s of 7 timings of all blocks of `rows` rows; packed: A in 12-row panels.
double Rate(int k, long rows, bool packed) {
  const long blocks = rows / kMr;
  std::vector<float> a(static_cast<size_t>(blocks * kMr * k), 0.5f), b(k * kNr, 0.25f);
  std::vector<float> c(static_cast<size_t>(blocks * kMr * kNr));
  const int inner = std::max(1, static_cast<int>(2e9 / (2.0 * blocks * kMr * kNr * k)));
  double best = 0;
  for (int rep = 0; rep < 7; ++rep) {
    const double start = omp_get_wtime();
    for (int it = 0; it < inner; ++it) {
#pragma omp parallel for schedule(static)
      for (long blk = 0; blk < blocks; ++blk) {
        const float* block_a = a.data() + blk * kMr * k;
        Block(block_a, packed ? 1 : k, packed ? kMr : 1, b.data(), k, c.data() + blk * kMr * kNr);
      }
    }
    const double seconds = (omp_get_wtime() - start) / inner;
    best = std::max(best, 2.0 * blocks * kMr * kNr * k / seconds * 1e-9);
  }
  return best;
}

double Peak() {
  double best = 0;
  for (int rep = 0; rep < 5; ++rep) {
    const long iterations = 20000000;
    const double start = omp_get_wtime();
    float sink = 0;
#pragma omp parallel reduction(+ : sink)
    {
      __m512 acc[24];
      const __m512 s = _mm512_set1_ps(0.999f), t = _mm512_set1_ps(1e-3f);
      for (int i = 0; i < 24; ++i) acc[i] = _mm512_set1_ps(1e-3f * i);
      for (long it = 0; it < iterations; ++it) {
#pragma GCC unroll 24
        for (int i = 0; i < 24; ++i) acc[i] = _mm512_fmadd_ps(acc[i], s, t);
      }
      __m512 sum = acc[0];
      for (int i = 1; i < 24; ++i) sum = _mm512_add_ps(sum, acc[i]);
      sink += _mm512_reduce_add_ps(sum);
    }
    const double seconds = omp_get_wtime() - start;
    if (sink == 0) std::puts("");  // keeps the loop
    best = std::max(best, 2.0 * 16 * 24 * iterations * omp_get_max_threads() / seconds * 1e-9);
  }
  return best;
}

}  // namespace

int main(int argc, char** argv) {
  const int k = argc > 1 ? std::atoi(argv[1]) : 256;
  const long rows = argc > 2 ? std::atol(argv[2]) : 1200;
  if (k < 1 || rows < 12) {
    std::fprintf(stderr, "microkernel_ceiling: error: k >= 1 and rows >= 12\n");
    return 1;
  }
  std::printf("%d threads, k %d, %ld rows\n", omp_get_max_threads(), k, rows);
  std::printf("register-only FMA loop      %7.1f GFLOP/s\n", Peak());
  std::printf("12 x 32 block, A packed     %7.1f GFLOP/s\n", Rate(k, rows, true));
  std::printf("12 x 32 block, A row-major  %7.1f GFLOP/s\n", Rate(k, rows, false));
  return 0;
}
#else
int main() {
  std::fprintf(stderr, "microkernel_ceiling: built without AVX-512 (-march=native on this CPU)\n");
  return 1;
}
#endif
