// Every layer's forward against a double-precision CPU reference, every backward against the
// analytic double backward and against central finite differences of the double reference
// (of the scalar L = sum(y * r), so dy = r), on random inputs of odd shapes. Each op runs twice
// and must give bitwise the same result.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <string>
#include <vector>

#include "lib/compute/activation.h"
#include "lib/compute/dropout.h"
#include "lib/compute/elementwise.h"
#include "lib/compute/layernorm.h"
#include "lib/compute/linear.h"
#include "lib/compute/loss.h"
#include "tests/cl_harness.h"

namespace silk {
namespace {

using test::Dot;
using test::ExpectWithin;
using test::LayerNormBackwardReference;
using test::LayerNormReference;
using test::Rt;
using test::ToDouble;
using Vec = std::vector<double>;

constexpr double kForwardTolerance = 1e-5;   // OpenCL float vs double reference
constexpr double kBackwardTolerance = 1e-5;  // OpenCL float vs analytic double backward
constexpr double kFdTolerance = 1e-6;        // finite differences vs analytic double backward

std::string Name(const char* layer, int64_t rows, int64_t cols) {
  return std::string(layer) + " " + std::to_string(rows) + "x" + std::to_string(cols);
}

// ---------------------------------------------------------------------------------------------
// Linear

Vec LinearRef(const Vec& x, const Vec& w, const Vec& b, int64_t n, int64_t in, int64_t out) {
  Vec y = test::MatMulTransB(x, w, n, in, out);
  for (int64_t i = 0; i < n; ++i)
    for (int64_t j = 0; j < out; ++j) y[i * out + j] += b[j];
  return y;
}

struct LinearCase {
  Shape x_shape;  // (..., in)
  int64_t out;
};

class LinearTest : public ::testing::TestWithParam<LinearCase> {};

TEST_P(LinearTest, ForwardBackwardMatchReferenceAndFiniteDifferences) {
  const LinearCase c = GetParam();
  const int64_t in = c.x_shape.back(), out = c.out;
  int64_t n = 1;
  for (size_t i = 0; i + 1 < c.x_shape.size(); ++i) n *= c.x_shape[i];
  Shape y_shape = c.x_shape;
  y_shape.back() = out;
  std::vector<float> hx, hw, hb, hr;
  Tensor x = test::RandomTensor(c.x_shape, 100 + n, &hx);
  Tensor w = test::RandomTensor({out, in}, 200 + in, &hw, -0.5f, 0.5f);
  Tensor b = test::RandomTensor({out}, 300 + out, &hb);
  Tensor dy = test::RandomTensor(y_shape, 400 + n, &hr);
  Tensor y = MakeTensor(Rt(), y_shape);
  Tensor dx = MakeTensor(Rt(), c.x_shape);
  Tensor dw = MakeTensor(Rt(), {out, in});
  Tensor db = MakeTensor(Rt(), {out});
  const std::string name = Name("linear", n, in) + "->" + std::to_string(out);

  const Vec dx_ref_x = ToDouble(hx), dw_ref_w = ToDouble(hw), b_ref = ToDouble(hb);
  const Vec r = ToDouble(hr);
  LinearForward(Rt(), x, w, b, y);
  const std::vector<float> y1 = Download(Rt(), y);
  ExpectWithin(name + " forward",
               test::RelativeError(y1, LinearRef(dx_ref_x, dw_ref_w, b_ref, n, in, out)),
               kForwardTolerance);

  // Analytic double backward of L = sum(y * r).
  Vec dx_ref(n * in, 0.0), dw_ref(out * in, 0.0), db_ref(out, 0.0);
  for (int64_t i = 0; i < n; ++i)
    for (int64_t j = 0; j < out; ++j) {
      db_ref[j] += r[i * out + j];
      for (int64_t p = 0; p < in; ++p) {
        dx_ref[i * in + p] += r[i * out + j] * dw_ref_w[j * in + p];
        dw_ref[j * in + p] += r[i * out + j] * dx_ref_x[i * in + p];
      }
    }
  LinearBackward(Rt(), x, w, dy, &dx, dw, db);
  const std::vector<float> dx1 = Download(Rt(), dx), dw1 = Download(Rt(), dw),
                           db1 = Download(Rt(), db);
  ExpectWithin(name + " dx", test::RelativeError(dx1, dx_ref), kBackwardTolerance);
  ExpectWithin(name + " dW", test::RelativeError(dw1, dw_ref), kBackwardTolerance);
  ExpectWithin(name + " db", test::RelativeError(db1, db_ref), kBackwardTolerance);

  auto loss_x = [&](const Vec& v) { return Dot(LinearRef(v, dw_ref_w, b_ref, n, in, out), r); };
  auto loss_w = [&](const Vec& v) { return Dot(LinearRef(dx_ref_x, v, b_ref, n, in, out), r); };
  auto loss_b = [&](const Vec& v) { return Dot(LinearRef(dx_ref_x, dw_ref_w, v, n, in, out), r); };
  ExpectWithin(name + " dx fd", test::FiniteDifferenceError(loss_x, dx_ref_x, dx_ref),
               kFdTolerance);
  ExpectWithin(name + " dW fd", test::FiniteDifferenceError(loss_w, dw_ref_w, dw_ref),
               kFdTolerance);
  ExpectWithin(name + " db fd", test::FiniteDifferenceError(loss_b, b_ref, db_ref), kFdTolerance);

  // Deterministic, and accumulate adds to what is there.
  LinearForward(Rt(), x, w, b, y);
  EXPECT_TRUE(test::BitwiseEqual(Download(Rt(), y), y1));
  LinearBackward(Rt(), x, w, dy, &dx, dw, db);
  EXPECT_TRUE(test::BitwiseEqual(Download(Rt(), dx), dx1));
  EXPECT_TRUE(test::BitwiseEqual(Download(Rt(), dw), dw1));
  EXPECT_TRUE(test::BitwiseEqual(Download(Rt(), db), db1));
  LinearBackward(Rt(), x, w, dy, &dx, dw, db, /*accumulate=*/true);
  Vec twice(db_ref.size());
  for (size_t i = 0; i < twice.size(); ++i) twice[i] = 2.0 * db_ref[i];
  ExpectWithin(name + " db accumulated", test::RelativeError(Download(Rt(), db), twice),
               kBackwardTolerance);
  twice.resize(dw_ref.size());
  for (size_t i = 0; i < twice.size(); ++i) twice[i] = 2.0 * dw_ref[i];
  EXPECT_LE(test::RelativeError(Download(Rt(), dw), twice), kBackwardTolerance);
}

INSTANTIATE_TEST_SUITE_P(OddShapes, LinearTest,
                         ::testing::Values(LinearCase{{1, 13}, 37}, LinearCase{{7, 37}, 13},
                                           LinearCase{{41, 13}, 13}, LinearCase{{64, 37}, 37},
                                           LinearCase{{2, 7, 13}, 37},
                                           // in >= 97 (4 panels): the CPU backend packs dy^T
                                           // and sums its columns as it packs (3 row blocks)
                                           LinearCase{{150, 131}, 29}),
                         [](const ::testing::TestParamInfo<LinearCase>& info) {
                           // "X2x7x13_Out37": the input's shape, the output width.
                           std::string name = "X";
                           for (size_t i = 0; i < info.param.x_shape.size(); ++i)
                             name += (i ? "x" : "") + std::to_string(info.param.x_shape[i]);
                           return name + "_Out" + std::to_string(info.param.out);
                         });

TEST(Linear, RejectsMismatchedShapes) {
  Tensor x = MakeTensor(Rt(), {7, 13});
  Tensor w = MakeTensor(Rt(), {37, 12});
  Tensor b = MakeTensor(Rt(), {37});
  Tensor y = MakeTensor(Rt(), {7, 37});
  EXPECT_THROW(LinearForward(Rt(), x, w, b, y), Error);
}

// ---------------------------------------------------------------------------------------------
// LayerNorm

struct RowsCols {
  int64_t rows, cols;
};

// The test's name: "Rows7_Cols37".
std::string RowsColsName(const ::testing::TestParamInfo<RowsCols>& info) {
  return "Rows" + std::to_string(info.param.rows) + "_Cols" + std::to_string(info.param.cols);
}

class LayerNormTest : public ::testing::TestWithParam<RowsCols> {};

// Both layouts (lib/compute/row_layout.h) run on every device: the GPU's one group per row is
// checked on PoCL too.
void CheckLayerNorm(RowLayout layout, int64_t rows, int64_t d) {
  std::vector<float> hx, hg, hb, hr, hprev;
  // Rows with an offset and a scale, as a residual stream has.
  Tensor x = test::RandomTensor({rows, d}, 500 + rows * d, &hx, -2.0f, 3.0f);
  Tensor g = test::RandomTensor({d}, 600 + d, &hg, 0.5f, 1.5f);
  Tensor b = test::RandomTensor({d}, 700 + d, &hb);
  Tensor dy = test::RandomTensor({rows, d}, 800 + rows, &hr);
  Tensor y = MakeTensor(Rt(), {rows, d});
  Tensor mean = MakeTensor(Rt(), {rows});
  Tensor rstd = MakeTensor(Rt(), {rows});
  Tensor dx = test::RandomTensor({rows, d}, 900 + rows, &hprev);
  Tensor dg = MakeTensor(Rt(), {d});
  Tensor dbias = MakeTensor(Rt(), {d});
  const std::string name = Name("layernorm", rows, d) + " (" + RowLayoutName(layout) + " per row)";
  const Vec xd = ToDouble(hx), gd = ToDouble(hg), bd = ToDouble(hb), r = ToDouble(hr);

  LayerNormForward(Rt(), x, g, b, y, mean, rstd, layout);
  const std::vector<float> y1 = Download(Rt(), y);
  ExpectWithin(name + " forward", test::RelativeError(y1, LayerNormReference(xd, gd, bd, rows, d)),
               kForwardTolerance);

  Vec dx_ref, dg_ref, db_ref;
  LayerNormBackwardReference(xd, gd, r, rows, d, &dx_ref, &dg_ref, &db_ref);
  // accumulate = true on dx: the residual stream's gradient is added to.
  LayerNormBackward(Rt(), x, g, mean, rstd, dy, &dx, dg, dbias, /*accumulate=*/false, layout);
  const std::vector<float> dx1 = Download(Rt(), dx), dg1 = Download(Rt(), dg),
                           db1 = Download(Rt(), dbias);
  ExpectWithin(name + " dx", test::RelativeError(dx1, dx_ref), kBackwardTolerance);
  ExpectWithin(name + " dgain", test::RelativeError(dg1, dg_ref), kBackwardTolerance);
  ExpectWithin(name + " dbias", test::RelativeError(db1, db_ref), kBackwardTolerance);

  auto loss_x = [&](const Vec& v) { return Dot(LayerNormReference(v, gd, bd, rows, d), r); };
  auto loss_g = [&](const Vec& v) { return Dot(LayerNormReference(xd, v, bd, rows, d), r); };
  auto loss_b = [&](const Vec& v) { return Dot(LayerNormReference(xd, gd, v, rows, d), r); };
  ExpectWithin(name + " dx fd", test::FiniteDifferenceError(loss_x, xd, dx_ref), kFdTolerance);
  ExpectWithin(name + " dgain fd", test::FiniteDifferenceError(loss_g, gd, dg_ref), kFdTolerance);
  ExpectWithin(name + " dbias fd", test::FiniteDifferenceError(loss_b, bd, db_ref), kFdTolerance);

  LayerNormForward(Rt(), x, g, b, y, mean, rstd, layout);
  EXPECT_TRUE(test::BitwiseEqual(Download(Rt(), y), y1));
  Upload(Rt(), dx, hprev);
  LayerNormBackward(Rt(), x, g, mean, rstd, dy, &dx, dg, dbias, /*accumulate=*/true, layout);
  Vec sum(dx_ref.size());
  for (size_t i = 0; i < sum.size(); ++i) sum[i] = hprev[i] + dx_ref[i];
  ExpectWithin(name + " dx accumulated", test::RelativeError(Download(Rt(), dx), sum),
               kBackwardTolerance);
  EXPECT_TRUE(test::BitwiseEqual(Download(Rt(), dg), [&] {
    std::vector<float> twice(dg1);
    for (size_t i = 0; i < twice.size(); ++i) twice[i] = dg1[i] + dg1[i];
    return twice;
  }()));
  // Without dx: only the gain and bias gradients, the same as with it; dx is left alone.
  const std::vector<float> dx_before = Download(Rt(), dx);
  LayerNormBackward(Rt(), x, g, mean, rstd, dy, nullptr, dg, dbias, /*accumulate=*/false, layout);
  EXPECT_TRUE(test::BitwiseEqual(Download(Rt(), dg), dg1));
  EXPECT_TRUE(test::BitwiseEqual(Download(Rt(), dbias), db1));
  EXPECT_TRUE(test::BitwiseEqual(Download(Rt(), dx), dx_before));
}

TEST_P(LayerNormTest, ForwardBackwardMatchReferenceAndFiniteDifferences) {
  const auto [rows, d] = GetParam();
  for (RowLayout layout : {RowLayout::kItemPerRow, RowLayout::kGroupPerRow}) {
    SCOPED_TRACE(RowLayoutName(layout));
    CheckLayerNorm(layout, rows, d);
  }
}

INSTANTIATE_TEST_SUITE_P(OddShapes, LayerNormTest,
                         ::testing::Values(RowsCols{1, 13}, RowsCols{7, 37}, RowsCols{41, 13},
                                           RowsCols{64, 37}, RowsCols{7, 300}, RowsCols{33, 1025}),
                         RowsColsName);

// The layout follows the device type unless forced (SILK_ROW_LAYOUT or an explicit layout).
TEST(RowLayout, FollowsTheDeviceTypeAndSilkRowLayout) {
  unsetenv("SILK_ROW_LAYOUT");
  const RowLayout automatic = ResolveRowLayout(Rt());
  std::fprintf(stderr, "[cl_harness] row layout on %s (%s): %s per row\n",
               Rt().device().device_name.c_str(), Rt().device().type.c_str(),
               RowLayoutName(automatic));
  EXPECT_EQ(automatic,
            Rt().device().type == "CPU" ? RowLayout::kItemPerRow : RowLayout::kGroupPerRow);
  EXPECT_EQ(ResolveRowLayout(Rt(), RowLayout::kItemPerRow), RowLayout::kItemPerRow);
  setenv("SILK_ROW_LAYOUT", "group", 1);
  EXPECT_EQ(ResolveRowLayout(Rt()), RowLayout::kGroupPerRow);
  EXPECT_EQ(ResolveRowLayout(Rt(), RowLayout::kItemPerRow), RowLayout::kItemPerRow);
  setenv("SILK_ROW_LAYOUT", "rows", 1);
  EXPECT_THROW(ResolveRowLayout(Rt()), Error);
  unsetenv("SILK_ROW_LAYOUT");
  // Group sizes: powers of two covering the row, at most 256.
  const cl::Kernel k = Rt().GetKernel("layernorm.cl", "layernorm_forward_group");
  EXPECT_EQ(RowGroupSize(Rt(), k, 1), 1u);
  EXPECT_EQ(RowGroupSize(Rt(), k, 41), 64u);
  EXPECT_EQ(RowGroupSize(Rt(), k, 1025), 256u);
}

// ---------------------------------------------------------------------------------------------
// ReLU, PReLU

class ActivationTest : public ::testing::TestWithParam<RowsCols> {};

TEST_P(ActivationTest, ReluMatchesReference) {
  const auto [rows, cols] = GetParam();
  std::vector<float> hx, hr;
  Tensor x = test::RandomTensor({rows, cols}, 1000 + rows, &hx);
  Tensor dy = test::RandomTensor({rows, cols}, 1100 + rows, &hr);
  Tensor y = MakeTensor(Rt(), {rows, cols});
  Tensor dx = MakeTensor(Rt(), {rows, cols});
  ReluForward(Rt(), x, y);
  ReluBackward(Rt(), x, dy, dx);
  Vec y_ref(hx.size()), dx_ref(hx.size());
  for (size_t i = 0; i < hx.size(); ++i) {
    y_ref[i] = std::max(0.0, double(hx[i]));
    dx_ref[i] = hx[i] > 0 ? hr[i] : 0.0;
  }
  const std::string name = Name("relu", rows, cols);
  const std::vector<float> y1 = Download(Rt(), y);
  ExpectWithin(name + " forward", test::RelativeError(y1, y_ref), 0.0);
  ExpectWithin(name + " dx", test::RelativeError(Download(Rt(), dx), dx_ref), 0.0);
  auto loss = [&](const Vec& v) {
    double s = 0.0;
    for (size_t i = 0; i < v.size(); ++i) s += std::max(0.0, v[i]) * hr[i];
    return s;
  };
  ExpectWithin(name + " dx fd", test::FiniteDifferenceError(loss, ToDouble(hx), dx_ref),
               kFdTolerance);
  ReluForward(Rt(), x, y);
  EXPECT_TRUE(test::BitwiseEqual(Download(Rt(), y), y1));
}

Vec PreluRef(const Vec& x, double a) {
  Vec y(x.size());
  for (size_t i = 0; i < x.size(); ++i) y[i] = x[i] >= 0 ? x[i] : a * x[i];
  return y;
}

TEST_P(ActivationTest, PreluMatchesReferenceAndFiniteDifferences) {
  const auto [rows, cols] = GetParam();
  std::vector<float> hx, hr;
  Tensor x = test::RandomTensor({rows, cols}, 1200 + rows, &hx);
  Tensor dy = test::RandomTensor({rows, cols}, 1300 + rows, &hr);
  const float a_value = 0.25f;  // torch.nn.PReLU()'s initial value
  Tensor a = test::UploadTensor({1}, {a_value});
  Tensor y = MakeTensor(Rt(), {rows, cols});
  Tensor dx = MakeTensor(Rt(), {rows, cols});
  Tensor da = MakeTensor(Rt(), {1});
  const Vec xd = ToDouble(hx), r = ToDouble(hr);
  PreluForward(Rt(), x, a, y);
  PreluBackward(Rt(), x, a, dy, &dx, da);
  Vec dx_ref(hx.size());
  double da_ref = 0.0;
  for (size_t i = 0; i < hx.size(); ++i) {
    dx_ref[i] = xd[i] >= 0 ? r[i] : a_value * r[i];
    if (xd[i] < 0) da_ref += r[i] * xd[i];
  }
  const std::string name = Name("prelu", rows, cols);
  const std::vector<float> y1 = Download(Rt(), y), da1 = Download(Rt(), da);
  ExpectWithin(name + " forward", test::RelativeError(y1, PreluRef(xd, a_value)),
               kForwardTolerance);
  ExpectWithin(name + " dx", test::RelativeError(Download(Rt(), dx), dx_ref), kBackwardTolerance);
  ExpectWithin(name + " da", test::RelativeError(da1, Vec{da_ref}), kBackwardTolerance);
  auto loss_x = [&](const Vec& v) { return Dot(PreluRef(v, a_value), r); };
  auto loss_a = [&](const Vec& v) { return Dot(PreluRef(xd, v[0]), r); };
  ExpectWithin(name + " dx fd", test::FiniteDifferenceError(loss_x, xd, dx_ref), kFdTolerance);
  ExpectWithin(name + " da fd", test::FiniteDifferenceError(loss_a, Vec{a_value}, Vec{da_ref}),
               kFdTolerance);
  PreluBackward(Rt(), x, a, dy, nullptr, da, /*accumulate=*/true);
  EXPECT_FLOAT_EQ(Download(Rt(), da)[0], 2.0f * da1[0]);
  PreluForward(Rt(), x, a, y);
  EXPECT_TRUE(test::BitwiseEqual(Download(Rt(), y), y1));
}

INSTANTIATE_TEST_SUITE_P(OddShapes, ActivationTest,
                         ::testing::Values(RowsCols{1, 13}, RowsCols{7, 37}, RowsCols{41, 13},
                                           RowsCols{64, 37}),
                         RowsColsName);

// ---------------------------------------------------------------------------------------------
// L1 loss

TEST(L1Loss, MeanAndMaskedMatchReferenceAndFiniteDifferences) {
  for (const RowsCols shape : {RowsCols{1, 13}, RowsCols{41, 37}, RowsCols{64, 202}}) {
    const auto [rows, cols] = shape;
    const int64_t n = rows * cols;
    std::vector<float> hp, ht;
    Tensor p = test::RandomTensor({rows, cols}, 1400 + n, &hp);
    Tensor t = test::RandomTensor({rows, cols}, 1500 + n, &ht);
    std::vector<float> hw(n);
    float mask_sum = 0.0f;
    for (int64_t i = 0; i < rows; ++i)
      for (int64_t j = 0; j < cols; ++j) {
        hw[i * cols + j] = (i % 3 != 0) ? 1.0f : 0.0f;  // a frame mask
        mask_sum += hw[i * cols + j];
      }
    Tensor w = test::UploadTensor({rows, cols}, hw);
    Tensor loss = MakeTensor(Rt(), {1});
    Tensor dp = MakeTensor(Rt(), {rows, cols});
    const Vec pd = ToDouble(hp), td = ToDouble(ht);
    for (const bool masked : {false, true}) {
      if (masked && mask_sum == 0.0f) continue;
      const Tensor* weight = masked ? &w : nullptr;
      const float norm = masked ? mask_sum : static_cast<float>(n);
      auto ref = [&](const Vec& v) {
        double s = 0.0;
        for (int64_t i = 0; i < n; ++i) s += (masked ? hw[i] : 1.0) * std::abs(v[i] - td[i]);
        return s / norm;
      };
      const std::string name = Name(masked ? "l1 masked" : "l1 mean", rows, cols);
      const float value = L1LossValue(Rt(), p, t, weight, norm, loss);
      ExpectWithin(name + " forward", test::RelativeError(std::vector<float>{value}, Vec{ref(pd)}),
                   kForwardTolerance);
      L1LossBackward(Rt(), p, t, weight, norm, dp);
      Vec dp_ref(n);
      for (int64_t i = 0; i < n; ++i) {
        const double diff = pd[i] - td[i];
        dp_ref[i] = (masked ? hw[i] : 1.0) * (diff > 0 ? 1.0 : (diff < 0 ? -1.0 : 0.0)) / norm;
      }
      // Gradients are ~1/n: compare relative to their own scale.
      const std::vector<float> dp1 = Download(Rt(), dp);
      std::vector<float> dp_scaled(n);
      Vec dp_ref_scaled(n);
      for (int64_t i = 0; i < n; ++i) {
        dp_scaled[i] = dp1[i] * norm;
        dp_ref_scaled[i] = dp_ref[i] * norm;
      }
      ExpectWithin(name + " dpred (x normaliser)", test::RelativeError(dp_scaled, dp_ref_scaled),
                   kBackwardTolerance);
      auto scaled_ref = [&](const Vec& v) { return ref(v) * norm; };
      ExpectWithin(name + " dpred fd (x normaliser)",
                   test::FiniteDifferenceError(scaled_ref, pd, dp_ref_scaled), kFdTolerance);
      EXPECT_EQ(L1LossValue(Rt(), p, t, weight, norm, loss), value);  // bitwise
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Dropout (lib/compute/dropout.h)

// The device's keep test is the host's, element for element, also where the row index times the
// width passes 2^32; the kept share is 1 - p; each site and each first row gives its own mask.
TEST(Dropout, DeviceMaskIsTheHostsAndKeepsOneMinusP) {
  const int64_t rows = 96, cols = 67;
  const std::vector<float> ones(rows * cols, 1.0f);
  const Tensor zeros = test::UploadTensor({cols}, std::vector<float>(cols, 0.0f));
  for (const double p : {0.1, 0.5}) {
    for (const int64_t first_row : {int64_t{0}, int64_t{5}, (int64_t{1} << 33) + 3}) {
      const DropoutDraw draw{p, DropoutStepKey(7, 1234), first_row};
      const uint64_t key = draw.SiteKey(3);
      const Tensor x = test::UploadTensor({rows, cols}, ones);
      BiasDropoutForward(Rt(), x, zeros, draw, key);
      const std::vector<float> got = Download(Rt(), x);
      const uint32_t threshold = DropoutThreshold(p);
      const float scale = static_cast<float>(1.0 / (1.0 - p));
      int64_t kept = 0, mismatches = 0;
      for (int64_t i = 0; i < rows * cols; ++i) {
        const bool keeps = DropoutKeeps(key, uint64_t(first_row * cols + i), threshold);
        kept += keeps;
        mismatches += got[i] != (keeps ? scale : 0.0f);
      }
      EXPECT_EQ(mismatches, 0) << "p " << p << " first row " << first_row;
      EXPECT_NEAR(double(kept) / double(rows * cols), 1.0 - p, 0.015);
    }
  }
  // Other sites, keys and first rows draw other masks.
  const DropoutDraw draw{0.5, DropoutStepKey(7, 1234), 0};
  const uint32_t half = DropoutThreshold(0.5);
  int same_site = 0, same_step = 0, same_shift = 0;
  for (uint64_t i = 0; i < 4096; ++i) {
    const bool k = DropoutKeeps(draw.SiteKey(0), i, half);
    same_site += k == DropoutKeeps(draw.SiteKey(1), i, half);
    same_step +=
        k == DropoutKeeps(DropoutDraw{0.5, DropoutStepKey(7, 1235), 0}.SiteKey(0), i, half);
    same_shift += k == DropoutKeeps(draw.SiteKey(0), i + 67, half);
  }
  for (int same : {same_site, same_step, same_shift}) EXPECT_NEAR(same / 4096.0, 0.5, 0.04);
  EXPECT_EQ(DropoutThreshold(0.0), 0u);
  EXPECT_EQ(DropoutThreshold(0.25), 1u << 30);
}

// Forward ((x + bias) / (1 - p) where kept) against the double reference, backward against the
// analytic backward and central finite differences of L = sum(y * r); p = 0 is x + bias exactly.
TEST(Dropout, ForwardBackwardMatchReferenceAndFiniteDifferences) {
  const int64_t rows = 37, cols = 29;
  const DropoutDraw draw{0.3, DropoutStepKey(2, 99), 11};
  const uint64_t key = draw.SiteKey(5);
  std::vector<float> x_host, b_host, r_host;
  const Tensor x = test::RandomTensor({rows, cols}, 41, &x_host);
  const Tensor bias = test::RandomTensor({cols}, 42, &b_host);
  const Tensor r = test::RandomTensor({rows, cols}, 43, &r_host);
  const uint32_t threshold = DropoutThreshold(draw.probability);
  auto mask = [&](int64_t i) {
    return DropoutKeeps(key, uint64_t(draw.first_row * cols + i), threshold)
               ? 1.0 / (1.0 - draw.probability)
               : 0.0;
  };
  auto forward = [&](const Vec& xs, const Vec& bs) {
    Vec y(xs.size());
    for (int64_t i = 0; i < rows * cols; ++i) y[i] = (xs[i] + bs[i % cols]) * mask(i);
    return y;
  };
  const Vec xd = ToDouble(x_host), bd = ToDouble(b_host), rd = ToDouble(r_host);
  BiasDropoutForward(Rt(), x, bias, draw, key);
  const std::vector<float> y = Download(Rt(), x);
  ExpectWithin("dropout forward", test::RelativeError(y, forward(xd, bd)), kForwardTolerance);
  const Tensor again = test::UploadTensor({rows, cols}, x_host);
  BiasDropoutForward(Rt(), again, bias, draw, key);
  EXPECT_TRUE(test::BitwiseEqual(y, Download(Rt(), again)));

  // dL/dx = r * mask (the bias's gradient is its column sum, computed by LinearBackward).
  const Tensor dx = MakeTensor(Rt(), {rows, cols});
  DropoutBackward(Rt(), r, dx, draw, key);
  Vec analytic(rows * cols);
  for (int64_t i = 0; i < rows * cols; ++i) analytic[i] = rd[i] * mask(i);
  ExpectWithin("dropout backward", test::RelativeError(Download(Rt(), dx), analytic),
               kBackwardTolerance);
  ExpectWithin("dropout backward vs finite differences",
               test::FiniteDifferenceError([&](const Vec& v) { return Dot(forward(v, bd), rd); },
                                           xd, analytic),
               kFdTolerance);
  DropoutBackward(Rt(), r, r, draw, key);  // in place
  EXPECT_TRUE(test::BitwiseEqual(Download(Rt(), dx), Download(Rt(), r)));

  const Tensor plain = test::UploadTensor({rows, cols}, x_host);
  BiasDropoutForward(Rt(), plain, bias, DropoutDraw{0.0, 1, 0}, key);
  const std::vector<float> sum = Download(Rt(), plain);
  int64_t exact = 0;
  for (int64_t i = 0; i < rows * cols; ++i) exact += sum[i] == x_host[i] + b_host[i % cols];
  EXPECT_EQ(exact, rows * cols);
}

TEST(Dropout, RejectsBadProbabilitiesAndShapes) {
  const Tensor x = MakeTensor(Rt(), {4, 6});
  const Tensor bias = MakeTensor(Rt(), {6}), wrong = MakeTensor(Rt(), {5});
  for (const double p : {1.0, -0.1, 1.5})
    EXPECT_THROW(BiasDropoutForward(Rt(), x, bias, DropoutDraw{p, 1, 0}, 1), Error);
  EXPECT_THROW(BiasDropoutForward(Rt(), x, wrong, DropoutDraw{0.1, 1, 0}, 1), Error);
  EXPECT_THROW(DropoutBackward(Rt(), x, bias, DropoutDraw{0.1, 1, 0}, 1), Error);
  EXPECT_THROW(BiasDropoutForward(Rt(), x, bias, DropoutDraw{0.1, 1, -1}, 1), Error);
}

}  // namespace
}  // namespace silk
