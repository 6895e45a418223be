// The fused kernels of the model against double-precision CPU references, their backwards
// against the analytic double backward and central finite differences of the double reference,
// as tests/cl_layers_test.cpp does for the unfused layers:
//   LinearReluForward / LinearReluBackward   y = max(x W^T + b, 0)
//   BiasResidualLayerNormForward             h = x W^T + b + residual, y = LN(h), with the
//                                            backward the model composes from LayerNormBackward
//                                            (accumulating into the residual) and LinearBackward.
// Shapes are odd and multiples of 8 (the kernels' vector path and their scalar tails).

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "lib/compute/layernorm.h"
#include "lib/compute/linear.h"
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

struct LinearShape {
  int64_t rows, in, out;
  std::string Name(const char* op) const {
    return std::string(op) + " " + std::to_string(rows) + "x" + std::to_string(in) + "->" +
           std::to_string(out);
  }
  // The test's name: "Rows7_In37_Out13".
  std::string CaseName() const {
    return "Rows" + std::to_string(rows) + "_In" + std::to_string(in) + "_Out" +
           std::to_string(out);
  }
};

// x W^T + b in double.
Vec Affine(const Vec& x, const Vec& w, const Vec& b, const LinearShape& s) {
  Vec y = test::MatMulTransB(x, w, s.rows, s.in, s.out);
  for (int64_t i = 0; i < s.rows; ++i)
    for (int64_t j = 0; j < s.out; ++j) y[i * s.out + j] += b[j];
  return y;
}

// The gradients of a Linear given d(output) g: dx = g W, dW = g^T x, db = column sums of g.
void AffineBackward(const Vec& x, const Vec& w, const Vec& g, const LinearShape& s, Vec* dx,
                    Vec* dw, Vec* db) {
  dx->assign(s.rows * s.in, 0.0);
  dw->assign(s.out * s.in, 0.0);
  db->assign(s.out, 0.0);
  for (int64_t i = 0; i < s.rows; ++i)
    for (int64_t j = 0; j < s.out; ++j) {
      const double gij = g[i * s.out + j];
      (*db)[j] += gij;
      for (int64_t p = 0; p < s.in; ++p) {
        (*dx)[i * s.in + p] += gij * w[j * s.in + p];
        (*dw)[j * s.in + p] += gij * x[i * s.in + p];
      }
    }
}

// ---------------------------------------------------------------------------------------------
// Linear + ReLU

Vec LinearReluRef(const Vec& x, const Vec& w, const Vec& b, const LinearShape& s) {
  Vec y = Affine(x, w, b, s);
  for (double& v : y) v = std::max(v, 0.0);
  return y;
}

class LinearReluTest : public ::testing::TestWithParam<LinearShape> {};

TEST_P(LinearReluTest, ForwardBackwardMatchReferenceAndFiniteDifferences) {
  const LinearShape s = GetParam();
  std::vector<float> hx, hw, hb, hr;
  Tensor x = test::RandomTensor({s.rows, s.in}, 10 + s.rows, &hx);
  Tensor w = test::RandomTensor({s.out, s.in}, 20 + s.in, &hw, -0.5f, 0.5f);
  Tensor b = test::RandomTensor({s.out}, 30 + s.out, &hb);
  Tensor dy = test::RandomTensor({s.rows, s.out}, 40 + s.rows, &hr);
  Tensor y = MakeTensor(Rt(), {s.rows, s.out});
  Tensor d_pre = MakeTensor(Rt(), {s.rows, s.out});
  Tensor dx = MakeTensor(Rt(), {s.rows, s.in});
  Tensor dw = MakeTensor(Rt(), {s.out, s.in});
  Tensor db = MakeTensor(Rt(), {s.out});
  const Vec xd = ToDouble(hx), wd = ToDouble(hw), bd = ToDouble(hb), r = ToDouble(hr);
  const std::string name = s.Name("linear+relu");

  LinearReluForward(Rt(), x, w, b, y);
  const std::vector<float> y1 = Download(Rt(), y);
  ExpectWithin(name + " forward", test::RelativeError(y1, LinearReluRef(xd, wd, bd, s)),
               kForwardTolerance);

  // Analytic double backward of L = sum(y * r): the ReLU mask is that of the double reference.
  const Vec pre = Affine(xd, wd, bd, s);
  Vec g(r.size());
  for (size_t i = 0; i < g.size(); ++i) g[i] = pre[i] > 0.0 ? r[i] : 0.0;
  Vec dx_ref, dw_ref, db_ref;
  AffineBackward(xd, wd, g, s, &dx_ref, &dw_ref, &db_ref);

  LinearReluBackward(Rt(), x, w, y, dy, d_pre, &dx, dw, db);
  const std::vector<float> d_pre1 = Download(Rt(), d_pre), dx1 = Download(Rt(), dx),
                           dw1 = Download(Rt(), dw), db1 = Download(Rt(), db);
  ExpectWithin(name + " d_pre", test::RelativeError(d_pre1, g), 0.0);
  ExpectWithin(name + " dx", test::RelativeError(dx1, dx_ref), kBackwardTolerance);
  ExpectWithin(name + " dW", test::RelativeError(dw1, dw_ref), kBackwardTolerance);
  ExpectWithin(name + " db", test::RelativeError(db1, db_ref), kBackwardTolerance);

  auto loss_x = [&](const Vec& v) { return Dot(LinearReluRef(v, wd, bd, s), r); };
  auto loss_w = [&](const Vec& v) { return Dot(LinearReluRef(xd, v, bd, s), r); };
  auto loss_b = [&](const Vec& v) { return Dot(LinearReluRef(xd, wd, v, s), r); };
  ExpectWithin(name + " dx fd", test::FiniteDifferenceError(loss_x, xd, dx_ref), kFdTolerance);
  ExpectWithin(name + " dW fd", test::FiniteDifferenceError(loss_w, wd, dw_ref), kFdTolerance);
  ExpectWithin(name + " db fd", test::FiniteDifferenceError(loss_b, bd, db_ref), kFdTolerance);

  // Deterministic; d_pre may alias dy (the model's use); accumulate adds.
  LinearReluForward(Rt(), x, w, b, y);
  EXPECT_TRUE(test::BitwiseEqual(Download(Rt(), y), y1));
  LinearReluBackward(Rt(), x, w, y, dy, dy, &dx, dw, db, /*accumulate=*/true);
  EXPECT_TRUE(test::BitwiseEqual(Download(Rt(), dy), d_pre1));
  Vec twice(db_ref.size());
  for (size_t i = 0; i < twice.size(); ++i) twice[i] = 2.0 * db_ref[i];
  ExpectWithin(name + " db accumulated", test::RelativeError(Download(Rt(), db), twice),
               kBackwardTolerance);
  twice.resize(dx_ref.size());
  for (size_t i = 0; i < twice.size(); ++i) twice[i] = 2.0 * dx_ref[i];
  ExpectWithin(name + " dx accumulated", test::RelativeError(Download(Rt(), dx), twice),
               kBackwardTolerance);
}

INSTANTIATE_TEST_SUITE_P(Shapes, LinearReluTest,
                         ::testing::Values(LinearShape{1, 13, 37}, LinearShape{7, 37, 13},
                                           LinearShape{41, 13, 16}, LinearShape{64, 24, 40},
                                           LinearShape{130, 16, 8},
                                           // in >= 97: the CPU backend masks dy, writes d_pre
                                           // and sums it as it packs d_pre^T
                                           LinearShape{150, 131, 29}, LinearShape{65, 128, 24}),
                         [](const ::testing::TestParamInfo<LinearShape>& info) {
                           return info.param.CaseName();
                         });

TEST(LinearRelu, RejectsMismatchedShapes) {
  Tensor x = MakeTensor(Rt(), {7, 13});
  Tensor w = MakeTensor(Rt(), {16, 13});
  Tensor b = MakeTensor(Rt(), {15});
  Tensor y = MakeTensor(Rt(), {7, 16});
  EXPECT_THROW(LinearReluForward(Rt(), x, w, b, y), Error);
  Tensor b16 = MakeTensor(Rt(), {16});
  Tensor y_short = MakeTensor(Rt(), {6, 16});
  EXPECT_THROW(
      LinearReluBackward(Rt(), x, w, y_short, y, y, nullptr, MakeTensor(Rt(), {16, 13}), b16),
      Error);
}

// ---------------------------------------------------------------------------------------------
// Bias + residual + LayerNorm

struct StreamCase {
  LinearShape linear;  // the Linear before the norm: (rows, in) -> (rows, d = out)
  bool has_residual;
};

class BiasResidualLayerNormTest : public ::testing::TestWithParam<StreamCase> {};

// The residual-stream step of the model: h = x W^T + lin_b (+ res), y = LN(h), and h goes on
// down the stream. With L = sum(y * r1) + sum(h * r2), the model's backward is
//   dh = r2 + LayerNormBackward(h, dy = r1)   (LayerNormBackward with accumulate into dh)
//   d res = dh;  dx, dW, d lin_b = LinearBackward(x, W, dh).
// In both layouts (lib/compute/row_layout.h): the GPU's one group per row is checked on PoCL too.
void CheckBiasResidualLayerNorm(const StreamCase& c, RowLayout layout) {
  const LinearShape& s = c.linear;
  const int64_t rows = s.rows, d = s.out;
  std::vector<float> hx, hw, hlb, hres, hg, hb, hr1, hr2;
  Tensor x = test::RandomTensor({rows, s.in}, 50 + rows, &hx);
  Tensor w = test::RandomTensor({d, s.in}, 60 + s.in, &hw, -0.5f, 0.5f);
  Tensor lin_b = test::RandomTensor({d}, 70 + d, &hlb);
  Tensor res = test::RandomTensor({rows, d}, 80 + rows, &hres, -2.0f, 3.0f);
  Tensor gain = test::RandomTensor({d}, 90 + d, &hg, 0.5f, 1.5f);
  Tensor beta = test::RandomTensor({d}, 100 + d, &hb);
  Tensor r1 = test::RandomTensor({rows, d}, 110 + rows, &hr1);
  hr2 = test::RandomVector(static_cast<size_t>(rows * d), 120 + rows);
  Tensor h = MakeTensor(Rt(), {rows, d});
  Tensor y = MakeTensor(Rt(), {rows, d});
  Tensor mean = MakeTensor(Rt(), {rows});
  Tensor rstd = MakeTensor(Rt(), {rows});
  const Vec xd = ToDouble(hx), wd = ToDouble(hw), lbd = ToDouble(hlb), gd = ToDouble(hg),
            bd = ToDouble(hb), rd1 = ToDouble(hr1), rd2 = ToDouble(hr2);
  const Vec resd = c.has_residual ? ToDouble(hres) : Vec(rows * d, 0.0);
  const std::string name = s.Name("bias+residual+layernorm") +
                           (c.has_residual ? "" : " (no residual)") + " (" + RowLayoutName(layout) +
                           " per row)";

  auto stream_ref = [&](const Vec& xv, const Vec& wv, const Vec& lbv, const Vec& resv) {
    Vec hv = Affine(xv, wv, lbv, s);
    for (size_t i = 0; i < hv.size(); ++i) hv[i] += resv[i];
    return hv;
  };
  const Vec h_ref = stream_ref(xd, wd, lbd, resd);

  auto run_forward = [&] {
    LinearNoBiasForward(Rt(), x, w, h);
    BiasResidualLayerNormForward(Rt(), h, lin_b, c.has_residual ? &res : nullptr, gain, beta, y,
                                 mean, rstd, layout);
  };
  run_forward();
  const std::vector<float> h1 = Download(Rt(), h), y1 = Download(Rt(), y);
  ExpectWithin(name + " h", test::RelativeError(h1, h_ref), kForwardTolerance);
  ExpectWithin(name + " forward",
               test::RelativeError(y1, LayerNormReference(h_ref, gd, bd, rows, d)),
               kForwardTolerance);
  // Same statistics as the unfused LayerNorm of the same h, bit for bit.
  Tensor y_plain = MakeTensor(Rt(), {rows, d});
  Tensor mean_plain = MakeTensor(Rt(), {rows});
  Tensor rstd_plain = MakeTensor(Rt(), {rows});
  LayerNormForward(Rt(), h, gain, beta, y_plain, mean_plain, rstd_plain, layout);
  EXPECT_TRUE(test::BitwiseEqual(Download(Rt(), y_plain), y1));
  EXPECT_TRUE(test::BitwiseEqual(Download(Rt(), mean_plain), Download(Rt(), mean)));
  EXPECT_TRUE(test::BitwiseEqual(Download(Rt(), rstd_plain), Download(Rt(), rstd)));

  // Analytic double backward of L = sum(y * r1) + sum(h * r2).
  Vec dh_ref, dgain_ref, dbeta_ref, dx_ref, dw_ref, dlb_ref;
  LayerNormBackwardReference(h_ref, gd, rd1, rows, d, &dh_ref, &dgain_ref, &dbeta_ref);
  for (size_t i = 0; i < dh_ref.size(); ++i) dh_ref[i] += rd2[i];
  AffineBackward(xd, wd, dh_ref, s, &dx_ref, &dw_ref, &dlb_ref);

  Tensor dh = test::UploadTensor({rows, d}, hr2);
  // accumulate = true adds into the gain/bias gradients too (the model zeroes them per step).
  Tensor dgain = test::UploadTensor({d}, std::vector<float>(d, 0.0f));
  Tensor dbeta = test::UploadTensor({d}, std::vector<float>(d, 0.0f));
  Tensor dx = MakeTensor(Rt(), {rows, s.in});
  Tensor dw = MakeTensor(Rt(), {d, s.in});
  Tensor dlb = MakeTensor(Rt(), {d});
  LayerNormBackward(Rt(), h, gain, mean, rstd, r1, &dh, dgain, dbeta, /*accumulate=*/true, layout);
  LinearBackward(Rt(), x, w, dh, &dx, dw, dlb);
  ExpectWithin(name + " d residual", test::RelativeError(Download(Rt(), dh), dh_ref),
               kBackwardTolerance);
  ExpectWithin(name + " dgain", test::RelativeError(Download(Rt(), dgain), dgain_ref),
               kBackwardTolerance);
  ExpectWithin(name + " dbias", test::RelativeError(Download(Rt(), dbeta), dbeta_ref),
               kBackwardTolerance);
  ExpectWithin(name + " dx", test::RelativeError(Download(Rt(), dx), dx_ref), kBackwardTolerance);
  ExpectWithin(name + " dW", test::RelativeError(Download(Rt(), dw), dw_ref), kBackwardTolerance);
  ExpectWithin(name + " d lin_bias", test::RelativeError(Download(Rt(), dlb), dlb_ref),
               kBackwardTolerance);

  auto loss = [&](const Vec& xv, const Vec& wv, const Vec& lbv, const Vec& resv, const Vec& gv,
                  const Vec& bv) {
    const Vec hv = stream_ref(xv, wv, lbv, resv);
    return Dot(LayerNormReference(hv, gv, bv, rows, d), rd1) + Dot(hv, rd2);
  };
  auto loss_x = [&](const Vec& v) { return loss(v, wd, lbd, resd, gd, bd); };
  auto loss_w = [&](const Vec& v) { return loss(xd, v, lbd, resd, gd, bd); };
  auto loss_lb = [&](const Vec& v) { return loss(xd, wd, v, resd, gd, bd); };
  auto loss_res = [&](const Vec& v) { return loss(xd, wd, lbd, v, gd, bd); };
  auto loss_g = [&](const Vec& v) { return loss(xd, wd, lbd, resd, v, bd); };
  auto loss_b = [&](const Vec& v) { return loss(xd, wd, lbd, resd, gd, v); };
  ExpectWithin(name + " dx fd", test::FiniteDifferenceError(loss_x, xd, dx_ref, 64), kFdTolerance);
  ExpectWithin(name + " dW fd", test::FiniteDifferenceError(loss_w, wd, dw_ref, 64), kFdTolerance);
  ExpectWithin(name + " d lin_bias fd", test::FiniteDifferenceError(loss_lb, lbd, dlb_ref, 64),
               kFdTolerance);
  ExpectWithin(name + " d residual fd", test::FiniteDifferenceError(loss_res, resd, dh_ref, 64),
               kFdTolerance);
  ExpectWithin(name + " dgain fd", test::FiniteDifferenceError(loss_g, gd, dgain_ref, 64),
               kFdTolerance);
  ExpectWithin(name + " dbias fd", test::FiniteDifferenceError(loss_b, bd, dbeta_ref, 64),
               kFdTolerance);

  // Deterministic.
  run_forward();
  EXPECT_TRUE(test::BitwiseEqual(Download(Rt(), h), h1));
  EXPECT_TRUE(test::BitwiseEqual(Download(Rt(), y), y1));
}

TEST_P(BiasResidualLayerNormTest, ForwardBackwardMatchReferenceAndFiniteDifferences) {
  for (RowLayout layout : {RowLayout::kItemPerRow, RowLayout::kGroupPerRow}) {
    SCOPED_TRACE(RowLayoutName(layout));
    CheckBiasResidualLayerNorm(GetParam(), layout);
  }
}

INSTANTIATE_TEST_SUITE_P(
    Shapes, BiasResidualLayerNormTest,
    ::testing::Values(StreamCase{{1, 13, 13}, true}, StreamCase{{7, 16, 37}, true},
                      StreamCase{{41, 13, 16}, true}, StreamCase{{64, 37, 40}, false},
                      StreamCase{{9, 24, 300}, true}, StreamCase{{5, 8, 13}, false}),
    [](const ::testing::TestParamInfo<StreamCase>& info) {
      return info.param.linear.CaseName() + (info.param.has_residual ? "_Residual" : "_NoResidual");
    });

TEST(BiasResidualLayerNorm, RejectsMismatchedShapes) {
  Tensor h = MakeTensor(Rt(), {7, 16});
  Tensor v16 = MakeTensor(Rt(), {16});
  Tensor v15 = MakeTensor(Rt(), {15});
  Tensor y = MakeTensor(Rt(), {7, 16});
  Tensor stats = MakeTensor(Rt(), {7});
  Tensor res_short = MakeTensor(Rt(), {6, 16});
  EXPECT_THROW(BiasResidualLayerNormForward(Rt(), h, v15, nullptr, v16, v16, y, stats, stats),
               Error);
  EXPECT_THROW(BiasResidualLayerNormForward(Rt(), h, v16, &res_short, v16, v16, y, stats, stats),
               Error);
}

}  // namespace
}  // namespace silk
