#pragma once

// Shared helpers for the cl_ tests, in the style of ggml's backend tests: one process-wide
// OpenCL runtime, random tensors, double-precision CPU references, relative errors, and a
// central finite-difference gradient checker on a double reference.
//
//   double err = silk::test::RelativeError(Download(rt, y), reference_y);
//   silk::test::Report("linear forward", err);   // prints, so the figures are in the log
//   EXPECT_LE(err, 1e-5);

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "lib/compute/device.h"
#include "lib/compute/tensor.h"

namespace silk::test {

// The one OpenCL runtime of the test binary (SILK_DEVICE or the default device). Never
// destroyed, so no OpenCL call runs during static destruction.
inline cl::Runtime& Rt() {
  static cl::Runtime* rt = [] {
    auto* runtime = new cl::Runtime();
    std::fprintf(stderr, "[cl_harness] device: %s / %s\n", runtime->device().platform_name.c_str(),
                 runtime->device().device_name.c_str());
    return runtime;
  }();
  return *rt;
}

// The folder for the tests' scratch files: $SILK_TEST_TMP when set (a relocated test binary, as
// in the bundle of scripts/bundle), else the build tree's test-tmp (SILK_TEST_TMP at build time).
inline std::string TmpDir() {
  const char* env = std::getenv("SILK_TEST_TMP");
  return env && *env ? env : SILK_TEST_TMP;
}

// n floats uniform in [lo, hi), the same for the same seed on every run.
inline std::vector<float> RandomVector(size_t n, uint32_t seed, float lo = -1.0f, float hi = 1.0f) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> dist(lo, hi);
  std::vector<float> v(n);
  for (float& x : v) x = dist(rng);
  return v;
}

// A device tensor of random values; its host copy in *host if given.
inline Tensor RandomTensor(const Shape& shape, uint32_t seed, std::vector<float>* host = nullptr,
                           float lo = -1.0f, float hi = 1.0f) {
  Tensor t = MakeTensor(Rt(), shape);
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  std::vector<float> values = RandomVector(static_cast<size_t>(n), seed, lo, hi);
  Upload(Rt(), t, values);
  if (host) *host = values;
  return t;
}

inline Tensor UploadTensor(const Shape& shape, const std::vector<float>& values) {
  Tensor t = MakeTensor(Rt(), shape);
  Upload(Rt(), t, values);
  return t;
}

inline std::vector<double> ToDouble(const std::vector<float>& v) {
  return std::vector<double>(v.begin(), v.end());
}

// max|got - want| / max(1, max|want|): the error relative to the output's scale.
template <typename A, typename B>
double RelativeError(const std::vector<A>& got, const std::vector<B>& want) {
  EXPECT_EQ(got.size(), want.size());
  double max_diff = 0.0, max_want = 0.0;
  for (size_t i = 0; i < std::min(got.size(), want.size()); ++i) {
    const double diff = std::abs(static_cast<double>(got[i]) - static_cast<double>(want[i]));
    if (!(diff <= max_diff)) max_diff = diff;  // NaN propagates as failure
    max_want = std::max(max_want, std::abs(static_cast<double>(want[i])));
  }
  return max_diff / std::max(1.0, max_want);
}

// Prints "[cl_harness] <what>: relative error 1.2e-07" so test logs carry the measured figures.
inline void Report(const std::string& what, double error) {
  std::fprintf(stderr, "[cl_harness] %-48s relative error %.3g\n", what.c_str(), error);
}

// Central finite differences of a scalar function f at x, step eps * max(1, |x_i|).
inline std::vector<double> NumericGradient(
    const std::function<double(const std::vector<double>&)>& f, std::vector<double> x,
    double eps = 1e-6) {
  std::vector<double> grad(x.size());
  for (size_t i = 0; i < x.size(); ++i) {
    const double saved = x[i];
    const double h = eps * std::max(1.0, std::abs(saved));
    x[i] = saved + h;
    const double plus = f(x);
    x[i] = saved - h;
    const double minus = f(x);
    x[i] = saved;
    grad[i] = (plus - minus) / (2.0 * h);
  }
  return grad;
}

// Checks an analytic gradient of the scalar double function f at x against central finite
// differences, on at most max_checks entries spread evenly over x. Returns
// max|fd - analytic| / max(1, max|analytic|) over the checked entries.
inline double FiniteDifferenceError(const std::function<double(const std::vector<double>&)>& f,
                                    std::vector<double> x, const std::vector<double>& analytic,
                                    size_t max_checks = 256, double eps = 1e-6) {
  EXPECT_EQ(x.size(), analytic.size());
  const size_t step = std::max<size_t>(1, x.size() / max_checks);
  double max_diff = 0.0, max_analytic = 0.0;
  for (size_t i = 0; i < x.size(); i += step) {
    const double saved = x[i];
    const double h = eps * std::max(1.0, std::abs(saved));
    x[i] = saved + h;
    const double plus = f(x);
    x[i] = saved - h;
    const double minus = f(x);
    x[i] = saved;
    const double diff = std::abs((plus - minus) / (2.0 * h) - analytic[i]);
    if (!(diff <= max_diff)) max_diff = diff;
    max_analytic = std::max(max_analytic, std::abs(analytic[i]));
  }
  return max_diff / std::max(1.0, max_analytic);
}

inline double Dot(const std::vector<double>& a, const std::vector<double>& b) {
  double s = 0.0;
  for (size_t i = 0; i < a.size(); ++i) s += a[i] * b[i];
  return s;
}

// Prints the figure (Report) and expects error <= tolerance.
inline void ExpectWithin(const std::string& what, double error, double tolerance) {
  Report(what, error);
  EXPECT_LE(error, tolerance) << what;
}

// Mean and 1 / sqrt(biased variance + 1e-5) of row i of x (rows, d), as torch.nn.LayerNorm.
inline void LayerNormRowStatistics(const std::vector<double>& x, int64_t i, int64_t d, double* mean,
                                   double* rstd) {
  double m = 0.0, var = 0.0;
  for (int64_t j = 0; j < d; ++j) m += x[i * d + j];
  m /= d;
  for (int64_t j = 0; j < d; ++j) var += (x[i * d + j] - m) * (x[i * d + j] - m);
  *mean = m;
  *rstd = 1.0 / std::sqrt(var / d + 1e-5);
}

// torch.nn.LayerNorm(d) of x (rows, d) in double (eps 1e-5, biased variance).
inline std::vector<double> LayerNormReference(const std::vector<double>& x,
                                              const std::vector<double>& gain,
                                              const std::vector<double>& bias, int64_t rows,
                                              int64_t d) {
  std::vector<double> y(x.size());
  for (int64_t i = 0; i < rows; ++i) {
    double mean, rstd;
    LayerNormRowStatistics(x, i, d, &mean, &rstd);
    for (int64_t j = 0; j < d; ++j) y[i * d + j] = (x[i * d + j] - mean) * rstd * gain[j] + bias[j];
  }
  return y;
}

// The analytic double backward of LayerNormReference given dy: dx, dgain, dbias.
inline void LayerNormBackwardReference(const std::vector<double>& x,
                                       const std::vector<double>& gain,
                                       const std::vector<double>& dy, int64_t rows, int64_t d,
                                       std::vector<double>* dx, std::vector<double>* dgain,
                                       std::vector<double>* dbias) {
  dx->assign(rows * d, 0.0);
  dgain->assign(d, 0.0);
  dbias->assign(d, 0.0);
  for (int64_t i = 0; i < rows; ++i) {
    double m, s;
    LayerNormRowStatistics(x, i, d, &m, &s);
    double mg = 0.0, mgx = 0.0;
    for (int64_t j = 0; j < d; ++j) {
      const double g = dy[i * d + j] * gain[j], xh = (x[i * d + j] - m) * s;
      mg += g / d;
      mgx += g * xh / d;
      (*dgain)[j] += dy[i * d + j] * xh;
      (*dbias)[j] += dy[i * d + j];
    }
    for (int64_t j = 0; j < d; ++j) {
      const double xh = (x[i * d + j] - m) * s;
      (*dx)[i * d + j] = s * (dy[i * d + j] * gain[j] - mg - xh * mgx);
    }
  }
}

// Row-major double references.
// c (m, n) = a (m, k) * b^T where b is (n, k): the Linear layout.
inline std::vector<double> MatMulTransB(const std::vector<double>& a, const std::vector<double>& b,
                                        int64_t m, int64_t k, int64_t n) {
  std::vector<double> c(m * n, 0.0);
  for (int64_t i = 0; i < m; ++i)
    for (int64_t j = 0; j < n; ++j) {
      double s = 0.0;
      for (int64_t p = 0; p < k; ++p) s += a[i * k + p] * b[j * k + p];
      c[i * n + j] = s;
    }
  return c;
}

// c (m, n) = a (m, k) * b (k, n).
inline std::vector<double> MatMul(const std::vector<double>& a, const std::vector<double>& b,
                                  int64_t m, int64_t k, int64_t n) {
  std::vector<double> c(m * n, 0.0);
  for (int64_t i = 0; i < m; ++i)
    for (int64_t p = 0; p < k; ++p)
      for (int64_t j = 0; j < n; ++j) c[i * n + j] += a[i * k + p] * b[p * n + j];
  return c;
}

// Bitwise equality of two float vectors (determinism checks).
inline bool BitwiseEqual(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](float x, float y) {
           uint32_t ux, uy;
           std::memcpy(&ux, &x, 4);
           std::memcpy(&uy, &y, 4);
           return ux == uy;
         });
}

}  // namespace silk::test
