// Relative-position table and multi-head attention (lib/compute/attention.h) against a double CPU
// reference of torch_reference.py's arithmetic, its analytic backward and central finite
// differences.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "lib/compute/attention.h"
#include "tests/cl_harness.h"

namespace silk {
namespace {

using test::Rt;
using Vec = std::vector<double>;

// Double-precision CPU reference of the relative-position MLP and of the attention op
// (torch_reference.py arithmetic), with the analytic backward.
namespace ref {

using Vec = std::vector<double>;

struct RelPosParams {
  int d_head = 0;
  Vec w1, b1;  // l1: (d_head, 1), (d_head)
  double slope = 0.25;
  Vec w2, b2;  // l2: (d_head, d_head) out x in, (d_head)
};

struct RelPosGrads {
  Vec w1, b1, w2, b2;
  double slope = 0;
};

// R(p), p = -(T-1)..T-1: (2T-1) x d_head. `pre` gets l1's output.
Vec RelPosForward(const RelPosParams& prm, int length, Vec* pre_out = nullptr) {
  const int n = 2 * length - 1, dh = prm.d_head;
  Vec pre(n * dh), table(n * dh);
  for (int c = 0; c < n; ++c)
    for (int u = 0; u < dh; ++u) pre[c * dh + u] = prm.w1[u] * (c - (length - 1)) + prm.b1[u];
  for (int c = 0; c < n; ++c)
    for (int o = 0; o < dh; ++o) {
      double acc = prm.b2[o];
      for (int u = 0; u < dh; ++u) {
        const double z = pre[c * dh + u];
        acc += prm.w2[o * dh + u] * (z > 0 ? z : prm.slope * z);
      }
      table[c * dh + o] = acc;
    }
  if (pre_out) *pre_out = pre;
  return table;
}

RelPosGrads RelPosBackward(const RelPosParams& prm, int length, const Vec& d_table) {
  const int n = 2 * length - 1, dh = prm.d_head;
  Vec pre;
  RelPosForward(prm, length, &pre);
  RelPosGrads g;
  g.w1.assign(dh, 0);
  g.b1.assign(dh, 0);
  g.w2.assign(dh * dh, 0);
  g.b2.assign(dh, 0);
  for (int c = 0; c < n; ++c) {
    const double p = c - (length - 1);
    for (int o = 0; o < dh; ++o) g.b2[o] += d_table[c * dh + o];
    for (int u = 0; u < dh; ++u) {
      const double z = pre[c * dh + u];
      const double h = z > 0 ? z : prm.slope * z;
      double dh_u = 0;
      for (int o = 0; o < dh; ++o) {
        g.w2[o * dh + u] += d_table[c * dh + o] * h;
        dh_u += d_table[c * dh + o] * prm.w2[o * dh + u];
      }
      const double dz = z > 0 ? dh_u : prm.slope * dh_u;
      if (z <= 0) g.slope += dh_u * z;
      g.w1[u] += dz * p;
      g.b1[u] += dz;
    }
  }
  return g;
}

struct Shape {
  int batch, length, heads, d_head;
  int d() const { return heads * d_head; }
};

// qkv: (B*T, 3d), table: (2T-1, d_head) -> out (B*T, d); probs (B,H,T,T) if asked.
Vec AttentionForward(const Shape& s, const Vec& qkv, const Vec& table, Vec* probs = nullptr) {
  const int T = s.length, dh = s.d_head, d = s.d(), w = 3 * d;
  const double scale = 1.0 / std::sqrt(static_cast<double>(dh));
  Vec out(static_cast<size_t>(s.batch) * T * d, 0.0);
  if (probs) probs->assign(static_cast<size_t>(s.batch) * s.heads * T * T, 0.0);
  std::vector<double> z(T);
  for (int b = 0; b < s.batch; ++b)
    for (int h = 0; h < s.heads; ++h)
      for (int i = 0; i < T; ++i) {
        const double* q = &qkv[(b * T + i) * w + h * dh];
        double zmax = -INFINITY;
        for (int j = 0; j < T; ++j) {
          const double* k = &qkv[(b * T + j) * w + d + h * dh];
          const double* r = &table[(j - i + T - 1) * dh];
          double acc = 0;
          for (int e = 0; e < dh; ++e) acc += q[e] * (k[e] + r[e]);
          z[j] = acc * scale;
          zmax = std::max(zmax, z[j]);
        }
        double sum = 0;
        for (int j = 0; j < T; ++j) sum += (z[j] = std::exp(z[j] - zmax));
        for (int j = 0; j < T; ++j) {
          const double p = z[j] / sum;
          if (probs) (*probs)[((b * s.heads + h) * T + i) * T + j] = p;
          const double* v = &qkv[(b * T + j) * w + 2 * d + h * dh];
          for (int e = 0; e < dh; ++e) out[(b * T + i) * d + h * dh + e] += p * v[e];
        }
      }
  return out;
}

// Analytic backward: d_qkv (B*T, 3d) and d_table (2T-1, d_head).
void AttentionBackward(const Shape& s, const Vec& qkv, const Vec& table, const Vec& d_out,
                       Vec* d_qkv, Vec* d_table) {
  const int T = s.length, dh = s.d_head, d = s.d(), w = 3 * d;
  const double scale = 1.0 / std::sqrt(static_cast<double>(dh));
  Vec probs;
  AttentionForward(s, qkv, table, &probs);
  d_qkv->assign(qkv.size(), 0.0);
  d_table->assign(table.size(), 0.0);
  std::vector<double> dp(T);
  for (int b = 0; b < s.batch; ++b)
    for (int h = 0; h < s.heads; ++h)
      for (int i = 0; i < T; ++i) {
        const double* p = &probs[((b * s.heads + h) * T + i) * T];
        const double* go = &d_out[(b * T + i) * d + h * dh];
        double dot = 0;
        for (int j = 0; j < T; ++j) {
          const double* v = &qkv[(b * T + j) * w + 2 * d + h * dh];
          double* dv = &(*d_qkv)[(b * T + j) * w + 2 * d + h * dh];
          double acc = 0;
          for (int e = 0; e < dh; ++e) {
            acc += go[e] * v[e];
            dv[e] += p[j] * go[e];
          }
          dp[j] = acc;
          dot += p[j] * acc;
        }
        const double* q = &qkv[(b * T + i) * w + h * dh];
        double* dq = &(*d_qkv)[(b * T + i) * w + h * dh];
        for (int j = 0; j < T; ++j) {
          const double dz = scale * p[j] * (dp[j] - dot);
          const double* k = &qkv[(b * T + j) * w + d + h * dh];
          double* dk = &(*d_qkv)[(b * T + j) * w + d + h * dh];
          const double* r = &table[(j - i + T - 1) * dh];
          double* dr = &(*d_table)[(j - i + T - 1) * dh];
          for (int e = 0; e < dh; ++e) {
            dq[e] += dz * (k[e] + r[e]);
            dk[e] += dz * q[e];
            dr[e] += dz * q[e];
          }
        }
      }
}

}  // namespace ref

// max|got - want| / max|want| (no floor: strict for small gradients).
template <typename A>
double ScaledError(const std::vector<A>& got, const Vec& want) {
  EXPECT_EQ(got.size(), want.size());
  double max_diff = 0, max_want = 0;
  for (size_t i = 0; i < std::min(got.size(), want.size()); ++i) {
    const double diff = std::abs(static_cast<double>(got[i]) - want[i]);
    if (!(diff <= max_diff)) max_diff = diff;
    max_want = std::max(max_want, std::abs(want[i]));
  }
  return max_diff / std::max(max_want, 1e-30);
}

Vec ToDouble(const std::vector<float>& v) { return Vec(v.begin(), v.end()); }

std::vector<float> ToFloat(const Vec& v) { return std::vector<float>(v.begin(), v.end()); }

// Values rounded to float, so the CPU and the device see the same inputs.
Vec RandomDoubles(size_t n, uint32_t seed, float lo = -1.0f, float hi = 1.0f) {
  return ToDouble(test::RandomVector(n, seed, lo, hi));
}

// Central differences of f on `count` entries of x spread over it (all when count >= size);
// returns {indices, gradients}.
std::pair<std::vector<size_t>, Vec> SampledNumericGradient(
    const std::function<double(const Vec&)>& f, Vec x, size_t count) {
  std::vector<size_t> indices;
  const size_t n = x.size();
  if (count >= n) {
    for (size_t i = 0; i < n; ++i) indices.push_back(i);
  } else {
    for (size_t s = 0; s < count; ++s) indices.push_back((s * 7919 + 13) % n);
  }
  Vec grad;
  for (size_t i : indices) {
    const double saved = x[i], h = 1e-6 * std::max(1.0, std::abs(saved));
    x[i] = saved + h;
    const double plus = f(x);
    x[i] = saved - h;
    const double minus = f(x);
    x[i] = saved;
    grad.push_back((plus - minus) / (2 * h));
  }
  return {indices, grad};
}

template <typename A>
Vec Gather(const std::vector<A>& v, const std::vector<size_t>& indices) {
  Vec out;
  for (size_t i : indices) out.push_back(static_cast<double>(v[i]));
  return out;
}

struct Case {
  int batch, length, heads, d_head;
};

class AttentionShapes : public ::testing::TestWithParam<Case> {};

// In both softmax layouts (lib/compute/row_layout.h): the GPU's one group per row runs on PoCL too.
// The fused path (cl_kernels/attention_cpu.cl) where the shape allows it.
void CheckAttention(const Case& c, RowLayout layout, AttentionPath path) {
  const ref::Shape s{c.batch, c.length, c.heads, c.d_head};
  const int T = c.length, d = s.d();
  const std::string label = "B" + std::to_string(c.batch) + " T" + std::to_string(T) + " H" +
                            std::to_string(c.heads) + " dh" + std::to_string(c.d_head) + " " +
                            (path == AttentionPath::kFused ? "fused" : RowLayoutName(layout));
  const size_t rows = static_cast<size_t>(c.batch) * T;
  const Vec qkv = RandomDoubles(rows * 3 * d, 11 + T, -1.5f, 1.5f);
  const Vec table = RandomDoubles(static_cast<size_t>(2 * T - 1) * c.d_head, 23 + T);
  const Vec d_out = RandomDoubles(rows * d, 37 + T);
  const Vec d_table_before = RandomDoubles(table.size(), 41 + T);  // accumulation check

  Arena arena(Rt());
  const Tensor qkv_t = test::UploadTensor({static_cast<int64_t>(rows), 3 * d}, ToFloat(qkv));
  const Tensor table_t = test::UploadTensor({2 * T - 1, c.d_head}, ToFloat(table));
  const Tensor d_out_t = test::UploadTensor({static_cast<int64_t>(rows), d}, ToFloat(d_out));
  const Tensor d_table_t = test::UploadTensor({2 * T - 1, c.d_head}, ToFloat(d_table_before));
  RelativeAttention attention(Rt(), c.heads);
  attention.set_row_layout(layout);
  attention.set_path(path);
  const Tensor out_t = attention.Forward(arena, qkv_t, table_t, c.batch);
  EXPECT_EQ(attention.fused(), path == AttentionPath::kFused);
  ASSERT_EQ(out_t.rows(), static_cast<int64_t>(rows));
  ASSERT_EQ(out_t.cols(), d);
  const std::vector<float> out = Download(Rt(), out_t);
  const std::vector<float> probs = Download(Rt(), attention.probabilities());
  const Tensor d_qkv_t = attention.Backward(arena, d_out_t, d_table_t);
  const std::vector<float> d_qkv = Download(Rt(), d_qkv_t);
  std::vector<float> d_table = Download(Rt(), d_table_t);
  for (size_t i = 0; i < d_table.size(); ++i) d_table[i] -= static_cast<float>(d_table_before[i]);

  Vec ref_probs;
  const Vec ref_out = ref::AttentionForward(s, qkv, table, &ref_probs);
  Vec ref_d_qkv, ref_d_table;
  ref::AttentionBackward(s, qkv, table, d_out, &ref_d_qkv, &ref_d_table);

  const double e_out = ScaledError(out, ref_out);
  const double e_probs = ScaledError(probs, ref_probs);
  const double e_dqkv = ScaledError(d_qkv, ref_d_qkv);
  const double e_dtable = ScaledError(d_table, ref_d_table);
  test::Report("attention forward " + label, e_out);
  test::Report("attention probabilities " + label, e_probs);
  test::Report("attention d_qkv vs analytic " + label, e_dqkv);
  test::Report("attention d_table vs analytic " + label, e_dtable);
  EXPECT_LE(e_out, 1e-5);
  EXPECT_LE(e_probs, 1e-5);
  EXPECT_LE(e_dqkv, 2e-5);
  EXPECT_LE(e_dtable, 2e-5);

  // Softmax rows sum to 1.
  double worst_sum = 0;
  for (size_t r = 0; r < probs.size() / T; ++r) {
    double sum = 0;
    for (int j = 0; j < T; ++j) sum += probs[r * T + j];
    worst_sum = std::max(worst_sum, std::abs(sum - 1.0));
  }
  test::Report("softmax |row sum - 1| " + label, worst_sum);
  EXPECT_LE(worst_sum, 1e-6);

  // The analytic double backward and the device backward against central differences of the
  // double forward, for the loss sum(out * d_out).
  const auto loss_qkv = [&](const Vec& x) {
    const Vec o = ref::AttentionForward(s, x, table);
    double l = 0;
    for (size_t i = 0; i < o.size(); ++i) l += o[i] * d_out[i];
    return l;
  };
  const auto loss_table = [&](const Vec& x) {
    const Vec o = ref::AttentionForward(s, qkv, x);
    double l = 0;
    for (size_t i = 0; i < o.size(); ++i) l += o[i] * d_out[i];
    return l;
  };
  const auto [qi, fd_qkv] = SampledNumericGradient(loss_qkv, qkv, 120);
  const auto [ti, fd_table] = SampledNumericGradient(loss_table, table, 60);
  const double e_ref_fd_q = ScaledError(Gather(ref_d_qkv, qi), fd_qkv);
  const double e_ref_fd_t = ScaledError(Gather(ref_d_table, ti), fd_table);
  const double e_dev_fd_q = ScaledError(Gather(d_qkv, qi), fd_qkv);
  const double e_dev_fd_t = ScaledError(Gather(d_table, ti), fd_table);
  test::Report("analytic d_qkv vs finite differences " + label, e_ref_fd_q);
  test::Report("analytic d_table vs finite differences " + label, e_ref_fd_t);
  test::Report("device d_qkv vs finite differences " + label, e_dev_fd_q);
  test::Report("device d_table vs finite differences " + label, e_dev_fd_t);
  EXPECT_LE(e_ref_fd_q, 1e-6);
  EXPECT_LE(e_ref_fd_t, 1e-6);
  EXPECT_LE(e_dev_fd_q, 2e-5);
  EXPECT_LE(e_dev_fd_t, 2e-5);
}

TEST_P(AttentionShapes, ForwardBackwardMatchDoubleReferenceAndFiniteDifferences) {
  const Case& c = GetParam();
  for (RowLayout layout : {RowLayout::kItemPerRow, RowLayout::kGroupPerRow}) {
    SCOPED_TRACE(RowLayoutName(layout));
    CheckAttention(c, layout, AttentionPath::kProducts);
  }
  if (c.d_head % 16 == 0 && c.d_head <= RelativeAttention::kMaxFusedHead &&
      c.length <= RelativeAttention::kMaxFusedLength) {
    SCOPED_TRACE("fused");
    CheckAttention(c, RowLayout::kAuto, AttentionPath::kFused);
  }
}

INSTANTIATE_TEST_SUITE_P(Shapes, AttentionShapes,
                         ::testing::Values(Case{1, 1, 3, 13}, Case{3, 7, 3, 13}, Case{1, 41, 3, 13},
                                           Case{3, 64, 2, 5}, Case{1, 64, 4, 16},
                                           Case{1, 300, 1, 4},
                                           // the fused path: the small preset's heads, one
                                           // key, keys in 4 vectors, d_head 64 and the
                                           // paper preset's 128
                                           Case{3, 41, 8, 32}, Case{2, 1, 2, 16},
                                           Case{2, 50, 2, 16}, Case{2, 17, 3, 64},
                                           Case{2, 41, 2, 128}, Case{1, 64, 1, 128}),
                         [](const ::testing::TestParamInfo<Case>& info) {
                           const Case& c = info.param;
                           return "B" + std::to_string(c.batch) + "_T" + std::to_string(c.length) +
                                  "_H" + std::to_string(c.heads) + "_dh" + std::to_string(c.d_head);
                         });

// 6.8: T = 3, columns c = 0..4 <-> p = -2..2; query 0 uses c = 2,3,4, query 1 c = 1,2,3,
// query 2 c = 0,1,2. With d_head 1, q = 1 and k = 0, logit(i,j) = R[c] exactly.
TEST(RelativeIndexMapping, MatchesTheHandComputedColumnsForLengthThree) {
  const std::vector<float> r = {0.1f, 0.5f, 1.7f, -0.8f, 2.9f};
  const int columns[3][3] = {{2, 3, 4}, {1, 2, 3}, {0, 1, 2}};
  std::vector<float> qkv(3 * 3, 0.0f);  // rows i, columns q, k, v
  for (int i = 0; i < 3; ++i) {
    qkv[i * 3 + 0] = 1.0f;
    qkv[i * 3 + 2] = static_cast<float>(i + 1);
  }
  Arena arena(Rt());
  RelativeAttention attention(Rt(), 1);
  const Tensor out_t =
      attention.Forward(arena, test::UploadTensor({3, 3}, qkv), test::UploadTensor({5, 1}, r), 1);
  const std::vector<float> probs = Download(Rt(), attention.probabilities());
  const std::vector<float> out = Download(Rt(), out_t);
  for (int i = 0; i < 3; ++i) {
    double z[3], sum = 0, expected_out = 0;
    for (int j = 0; j < 3; ++j) sum += (z[j] = std::exp(static_cast<double>(r[columns[i][j]])));
    for (int j = 0; j < 3; ++j) {
      EXPECT_NEAR(probs[i * 3 + j], z[j] / sum, 1e-6) << "query " << i << " key " << j;
      expected_out += z[j] / sum * (j + 1);
    }
    EXPECT_NEAR(out[i], expected_out, 1e-6) << "query " << i;
  }
  // Column c of the table feeds exactly the (i, j) with j - i = c - 2: d_table[c] = sum of
  // those d_logits, each q = 1. Check the gather's inverse through the backward.
  const Tensor d_table_t = test::UploadTensor({5, 1}, std::vector<float>(5, 0.0f));
  attention.Backward(arena, test::UploadTensor({3, 1}, {1.0f, -2.0f, 0.5f}), d_table_t);
  const std::vector<float> d_table = Download(Rt(), d_table_t);
  const double g[3] = {1.0, -2.0, 0.5};
  double expected[5] = {0, 0, 0, 0, 0};
  for (int i = 0; i < 3; ++i) {
    double z[3], sum = 0, mean_v = 0;
    for (int j = 0; j < 3; ++j) sum += (z[j] = std::exp(static_cast<double>(r[columns[i][j]])));
    for (int j = 0; j < 3; ++j) mean_v += z[j] / sum * (j + 1);
    for (int j = 0; j < 3; ++j) expected[columns[i][j]] += g[i] * z[j] / sum * ((j + 1) - mean_v);
  }
  for (int col = 0; col < 5; ++col) EXPECT_NEAR(d_table[col], expected[col], 1e-6) << "c " << col;
}

ref::RelPosParams RandomRelPos(int d_head, uint32_t seed) {
  ref::RelPosParams p;
  p.d_head = d_head;
  p.w1 = RandomDoubles(d_head, seed, -0.6f, 0.6f);
  p.b1 = RandomDoubles(d_head, seed + 1);
  p.slope = 0.3;
  p.w2 = RandomDoubles(d_head * d_head, seed + 2, -0.5f, 0.5f);
  p.b2 = RandomDoubles(d_head, seed + 3);
  return p;
}

void UploadRelPos(const ref::RelPosParams& p, RelativePositionTable* table) {
  Upload(Rt(), table->w.l1_weight, ToFloat(p.w1));
  Upload(Rt(), table->w.l1_bias, ToFloat(p.b1));
  Upload(Rt(), table->w.prelu_weight, {static_cast<float>(p.slope)});
  Upload(Rt(), table->w.l2_weight, ToFloat(p.w2));
  Upload(Rt(), table->w.l2_bias, ToFloat(p.b2));
  for (const auto& np : table->Parameters())  // stale values: Backward must overwrite them
    Upload(Rt(), np.grad, std::vector<float>(static_cast<size_t>(np.grad.numel()), 5.0f));
}

TEST(RelativePositionTable, ForwardBackwardMatchDoubleReferenceAndFiniteDifferences) {
  for (const int T : {1, 7, 41, 64}) {
    for (const int d_head : {13, 16}) {
      const std::string label = "T" + std::to_string(T) + " dh" + std::to_string(d_head);
      ref::RelPosParams p = RandomRelPos(d_head, 100 + T + d_head);
      p.slope = static_cast<float>(p.slope);
      RelativePositionTable table(Rt(), d_head);
      UploadRelPos(p, &table);
      Arena arena(Rt());
      Tensor d_table_t;
      const Tensor table_t = table.Forward(arena, T, &d_table_t);
      ASSERT_EQ(table_t.rows(), 2 * T - 1);
      EXPECT_EQ(Download(Rt(), d_table_t), std::vector<float>(d_table_t.numel(), 0.0f));
      const Vec ref_table = ref::RelPosForward(p, T);
      const double e_fwd = ScaledError(Download(Rt(), table_t), ref_table);
      test::Report("relpos table forward " + label, e_fwd);
      EXPECT_LE(e_fwd, 1e-5);

      const Vec d_table = RandomDoubles(ref_table.size(), 7 + T);
      Upload(Rt(), d_table_t, ToFloat(d_table));
      table.Backward(arena, d_table_t);
      const ref::RelPosGrads g = ref::RelPosBackward(p, T, d_table);

      // Finite differences of sum(R * d_table) over every parameter.
      Vec flat = p.w1;
      for (const Vec* v : {&p.b1, &p.w2, &p.b2}) flat.insert(flat.end(), v->begin(), v->end());
      flat.push_back(p.slope);
      const auto loss = [&](const Vec& x) {
        ref::RelPosParams q = p;
        size_t k = 0;
        for (Vec* v : {&q.w1, &q.b1, &q.w2, &q.b2})
          for (double& e : *v) e = x[k++];
        q.slope = x[k];
        const Vec r = ref::RelPosForward(q, T);
        double l = 0;
        for (size_t i = 0; i < r.size(); ++i) l += r[i] * d_table[i];
        return l;
      };
      const Vec fd = test::NumericGradient(loss, flat);
      Vec analytic = g.w1;
      for (const Vec* v : {&g.b1, &g.w2, &g.b2})
        analytic.insert(analytic.end(), v->begin(), v->end());
      analytic.push_back(g.slope);
      const double e_ref_fd = ScaledError(analytic, fd);
      test::Report("relpos analytic grads vs finite differences " + label, e_ref_fd);
      EXPECT_LE(e_ref_fd, 1e-6);

      const struct {
        const char* name;
        Tensor grad;
        Vec want;
      } checks[] = {{"l1.weight", table.g.l1_weight, g.w1},
                    {"l1.bias", table.g.l1_bias, g.b1},
                    {"act.weight", table.g.prelu_weight, {g.slope}},
                    {"l2.weight", table.g.l2_weight, g.w2},
                    {"l2.bias", table.g.l2_bias, g.b2}};
      for (const auto& check : checks) {
        const double e = ScaledError(Download(Rt(), check.grad), check.want);
        test::Report(std::string("relpos d_") + check.name + " " + label, e);
        EXPECT_LE(e, 2e-5) << check.name;
      }
      // accumulate = true adds a second copy of every gradient.
      table.Backward(arena, d_table_t, /*accumulate=*/true);
      for (const auto& check : checks) {
        Vec twice = check.want;
        for (double& x : twice) x *= 2;
        EXPECT_LE(ScaledError(Download(Rt(), check.grad), twice), 2e-5) << check.name;
      }
    }
  }
}

// The whole path as the model uses it: one table, two layers of attention accumulating into
// one d_table, one MLP backward; the MLP's gradients against finite differences of the
// double reference of the composition.
TEST(RelativePositionTable, GradientAccumulatesOverLayers) {
  const ref::Shape s{2, 9, 3, 5};
  const int T = s.length, d = s.d();
  const ref::RelPosParams p = RandomRelPos(s.d_head, 5);
  const size_t rows = static_cast<size_t>(s.batch) * T;
  const Vec qkv1 = RandomDoubles(rows * 3 * d, 1), qkv2 = RandomDoubles(rows * 3 * d, 2);
  const Vec g1 = RandomDoubles(rows * d, 3), g2 = RandomDoubles(rows * d, 4);

  RelativePositionTable table(Rt(), s.d_head);
  UploadRelPos(p, &table);
  Arena arena(Rt());
  Tensor d_table_t;
  const Tensor table_t = table.Forward(arena, T, &d_table_t);
  RelativeAttention layer1(Rt(), s.heads), layer2(Rt(), s.heads);
  layer1.Forward(arena, test::UploadTensor({static_cast<int64_t>(rows), 3 * d}, ToFloat(qkv1)),
                 table_t, s.batch);
  layer2.Forward(arena, test::UploadTensor({static_cast<int64_t>(rows), 3 * d}, ToFloat(qkv2)),
                 table_t, s.batch);
  layer2.Backward(arena, test::UploadTensor({static_cast<int64_t>(rows), d}, ToFloat(g2)),
                  d_table_t);
  layer1.Backward(arena, test::UploadTensor({static_cast<int64_t>(rows), d}, ToFloat(g1)),
                  d_table_t);
  table.Backward(arena, d_table_t);

  const auto loss = [&](const Vec& w2) {
    ref::RelPosParams q = p;
    q.w2 = w2;
    const Vec r = ref::RelPosForward(q, T);
    const Vec o1 = ref::AttentionForward(s, qkv1, r), o2 = ref::AttentionForward(s, qkv2, r);
    return test::Dot(o1, g1) + test::Dot(o2, g2);
  };
  const Vec fd = test::NumericGradient(loss, p.w2);
  const double e = ScaledError(Download(Rt(), table.g.l2_weight), fd);
  test::Report("relpos d_l2.weight through 2 layers vs finite differences", e);
  EXPECT_LE(e, 2e-5);
  const auto loss_slope = [&](const Vec& a) {
    ref::RelPosParams q = p;
    q.slope = a[0];
    const Vec r = ref::RelPosForward(q, T);
    return test::Dot(ref::AttentionForward(s, qkv1, r), g1) +
           test::Dot(ref::AttentionForward(s, qkv2, r), g2);
  };
  const Vec fd_slope = test::NumericGradient(loss_slope, {p.slope});
  const double e_slope = ScaledError(Download(Rt(), table.g.prelu_weight), fd_slope);
  test::Report("relpos d_act.weight through 2 layers vs finite differences", e_slope);
  EXPECT_LE(e_slope, 2e-5);
}

TEST(RelativeAttention, TwoRunsAreBitwiseEqual) {
  const int batch = 3, T = 41, heads = 3, d_head = 13, d = heads * d_head;
  const std::vector<float> qkv = test::RandomVector(batch * T * 3 * d, 9);
  const std::vector<float> d_out = test::RandomVector(batch * T * d, 10);
  for (RowLayout layout : {RowLayout::kItemPerRow, RowLayout::kGroupPerRow}) {
    SCOPED_TRACE(RowLayoutName(layout));
    std::vector<float> results[2][3];
    for (auto& result : results) {
      RelativePositionTable table(Rt(), d_head);
      table.Initialize(42);
      Arena arena(Rt());
      Tensor d_table;
      const Tensor r = table.Forward(arena, T, &d_table);
      RelativeAttention attention(Rt(), heads);
      attention.set_row_layout(layout);
      const Tensor out =
          attention.Forward(arena, test::UploadTensor({batch * T, 3 * d}, qkv), r, batch);
      const Tensor d_qkv =
          attention.Backward(arena, test::UploadTensor({batch * T, d}, d_out), d_table);
      table.Backward(arena, d_table);
      result[0] = Download(Rt(), out);
      result[1] = Download(Rt(), d_qkv);
      result[2] = Download(Rt(), table.g.l2_weight);
    }
    for (int k = 0; k < 3; ++k) EXPECT_TRUE(test::BitwiseEqual(results[0][k], results[1][k])) << k;
  }
}

TEST(RelativeAttention, RejectsMismatchedShapes) {
  Arena arena(Rt());
  RelativeAttention attention(Rt(), 3);
  const Tensor qkv = MakeTensor(Rt(), {14, 117});                                     // d = 39
  EXPECT_THROW(attention.Forward(arena, qkv, MakeTensor(Rt(), {13, 13}), 3), Error);  // 14 % 3
  EXPECT_THROW(attention.Forward(arena, qkv, MakeTensor(Rt(), {12, 13}), 2), Error);  // 2T-1 = 13
  EXPECT_THROW(attention.Forward(arena, qkv, MakeTensor(Rt(), {13, 12}), 2), Error);
}

}  // namespace
}  // namespace silk
