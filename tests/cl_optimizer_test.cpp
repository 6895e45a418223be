// AdamW with global gradient clipping (lib/compute/optimizer.h) against a double CPU reference of
// torch.optim.AdamW + torch.nn.utils.clip_grad_norm_.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "lib/compute/optimizer.h"
#include "tests/cl_harness.h"

namespace silk {
namespace {

using test::Rt;
using Vec = std::vector<double>;

struct RefParam {
  Vec value, m, v;
  bool decay;
};

// One torch step over all parameters; returns the gradient norm before clipping.
double ReferenceStep(std::vector<RefParam>& params, const std::vector<Vec>& grads, double lr,
                     int64_t t, const AdamWOptions& o) {
  double sum_sq = 0;
  for (const Vec& g : grads)
    for (double x : g) sum_sq += x * x;
  const double norm = std::sqrt(sum_sq);
  const double clip = o.max_grad_norm > 0 ? std::min(1.0, o.max_grad_norm / (norm + 1e-6)) : 1.0;
  const double b1 = o.beta1, b2 = o.beta2;
  const double bias1 = 1 - std::pow(b1, t), bias2 = 1 - std::pow(b2, t);
  for (size_t k = 0; k < params.size(); ++k) {
    RefParam& p = params[k];
    for (size_t i = 0; i < p.value.size(); ++i) {
      const double g = grads[k][i] * clip;
      if (p.decay) p.value[i] *= 1 - lr * o.weight_decay;
      p.m[i] = b1 * p.m[i] + (1 - b1) * g;
      p.v[i] = b2 * p.v[i] + (1 - b2) * g * g;
      p.value[i] -= lr / bias1 * p.m[i] / (std::sqrt(p.v[i]) / std::sqrt(bias2) + o.eps);
    }
  }
  return norm;
}

// max|got - want| / max|want|.
double ScaledError(const Vec& got, const Vec& want) {
  double max_diff = 0, max_want = 0;
  for (size_t i = 0; i < want.size(); ++i) {
    const double diff = std::abs(got[i] - want[i]);
    if (!(diff <= max_diff)) max_diff = diff;
    max_want = std::max(max_want, std::abs(want[i]));
  }
  return max_diff / max_want;
}

Vec ToDouble(const std::vector<float>& v) { return Vec(v.begin(), v.end()); }

const std::vector<Shape> kShapes = {{7, 5}, {5}, {3, 7}, {1}};
const bool kDecay[] = {true, false, true, false};

// Parameters either each in a buffer of its own, or all in one flat value buffer and one flat
// gradient buffer with gaps between them (the gaps must stay untouched).
struct DeviceParams {
  std::vector<Tensor> values, grads;
  cl::Buffer flat_values, flat_grads;
  size_t flat_floats = 0;

  DeviceParams(bool flat) {
    if (flat) {
      for (const Shape& s : kShapes) flat_floats += Numel(s) + 3;
      flat_values = cl::Buffer(Rt().context(), flat_floats * sizeof(float));
      flat_grads = cl::Buffer(Rt().context(), (flat_floats + 5) * sizeof(float));
      const std::vector<float> sentinel(flat_floats + 5, 7.0f);
      Rt().queue().Write(flat_values, 0, flat_floats * sizeof(float), sentinel.data());
      Rt().queue().Write(flat_grads, 0, (flat_floats + 5) * sizeof(float), sentinel.data());
    }
    int64_t offset = 1;
    for (const Shape& s : kShapes) {
      if (flat) {
        values.push_back(TensorOver(flat_values, offset, s));
        grads.push_back(TensorOver(flat_grads, offset + 4, s));  // a different layout
        offset += Numel(s) + 3;
      } else {
        values.push_back(MakeTensor(Rt(), s));
        grads.push_back(MakeTensor(Rt(), s));
      }
    }
  }
  static int64_t Numel(const Shape& s) {
    int64_t n = 1;
    for (int64_t d : s) n *= d;
    return n;
  }
  std::vector<AdamW::Parameter> Parameters() const {
    std::vector<AdamW::Parameter> out;
    for (size_t k = 0; k < values.size(); ++k) out.push_back({values[k], grads[k], kDecay[k]});
    return out;
  }
};

struct Scenario {
  bool flat;
  float weight_decay;
  float max_norm;
  float grad_scale;  // 1: norm ~4.6, clipped at 1; 0.05: norm ~0.23, clip inactive
  const char* name;
};

class AdamWScenarios : public ::testing::TestWithParam<Scenario> {};

TEST_P(AdamWScenarios, MatchesTorchAdamWForSeveralSteps) {
  const Scenario sc = GetParam();
  AdamWOptions options;
  options.weight_decay = sc.weight_decay;
  options.max_grad_norm = sc.max_norm;
  DeviceParams dev(sc.flat);
  std::vector<RefParam> ref;
  for (size_t k = 0; k < kShapes.size(); ++k) {
    const std::vector<float> init =
        test::RandomVector(static_cast<size_t>(DeviceParams::Numel(kShapes[k])), 100 + k);
    Upload(Rt(), dev.values[k], init);
    ref.push_back({ToDouble(init), Vec(init.size(), 0.0), Vec(init.size(), 0.0), kDecay[k]});
  }
  AdamW adamw(Rt(), dev.Parameters(), options);
  EXPECT_EQ(adamw.parameter_count(), 35 + 5 + 21 + 1);
  EXPECT_EQ(adamw.update_launches(), sc.flat ? 1 : 4);
  const float lrs[] = {0.01f, 0.03f, 0.02f, 0.05f, 0.01f, 0.02f};
  bool clipped = false;
  for (int step = 1; step <= 6; ++step) {
    std::vector<Vec> grads;
    for (size_t k = 0; k < kShapes.size(); ++k) {
      std::vector<float> g =
          test::RandomVector(static_cast<size_t>(DeviceParams::Numel(kShapes[k])), 1000 * step + k);
      for (float& x : g) x *= sc.grad_scale;
      Upload(Rt(), dev.grads[k], g);
      grads.push_back(ToDouble(g));
    }
    const double norm = ReferenceStep(ref, grads, lrs[step - 1], step, options);
    clipped = clipped || norm > 1.0;
    adamw.Step(lrs[step - 1]);
    EXPECT_EQ(adamw.step(), step);
    EXPECT_NEAR(adamw.LastGradientNorm(), norm, 1e-6 * norm);
    Vec got, want;
    for (size_t k = 0; k < kShapes.size(); ++k) {
      const Vec v = ToDouble(Download(Rt(), dev.values[k]));
      got.insert(got.end(), v.begin(), v.end());
      want.insert(want.end(), ref[k].value.begin(), ref[k].value.end());
      EXPECT_EQ(Download(Rt(), dev.grads[k]), std::vector<float>(grads[k].begin(), grads[k].end()))
          << "gradients must not be modified";
    }
    const double e = ScaledError(got, want);
    test::Report(std::string("adamw ") + sc.name + " step " + std::to_string(step), e);
    EXPECT_LE(e, 1e-6);
  }
  EXPECT_EQ(clipped, sc.grad_scale > 0.5f) << "the scenario's clipping state";
  std::vector<float> m, v;
  adamw.SaveState(&m, &v);
  Vec want_m, want_v;
  for (const RefParam& p : ref) {
    want_m.insert(want_m.end(), p.m.begin(), p.m.end());
    want_v.insert(want_v.end(), p.v.begin(), p.v.end());
  }
  const double e_m = ScaledError(ToDouble(m), want_m), e_v = ScaledError(ToDouble(v), want_v);
  test::Report(std::string("adamw first moment ") + sc.name, e_m);
  test::Report(std::string("adamw second moment ") + sc.name, e_v);
  EXPECT_LE(e_m, 1e-5);
  EXPECT_LE(e_v, 1e-5);
  if (sc.flat) {  // the gaps between the tensors are untouched
    std::vector<float> all(dev.flat_floats);
    Rt().queue().Read(dev.flat_values, 0, all.size() * sizeof(float), all.data());
    int64_t offset = 0;
    for (const Shape& s : kShapes) {
      EXPECT_EQ(all[offset], 7.0f);
      offset += DeviceParams::Numel(s) + 3;
      EXPECT_EQ(all[offset - 1], 7.0f);
      EXPECT_EQ(all[offset - 2], 7.0f);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(
    Cases, AdamWScenarios,
    ::testing::Values(Scenario{false, 0.01f, 1.0f, 1.0f, "separate_decay_clipped"},
                      Scenario{false, 0.01f, 1.0f, 0.05f, "separate_decay_unclipped"},
                      Scenario{false, 0.0f, 1.0f, 1.0f, "separate_nodecay_clipped"},
                      Scenario{false, 0.0f, 0.0f, 0.05f, "separate_nodecay_noclip"},
                      Scenario{true, 0.01f, 1.0f, 1.0f, "flat_decay_clipped"},
                      Scenario{true, 0.01f, 1.0f, 0.05f, "flat_decay_unclipped"}),
    [](const ::testing::TestParamInfo<Scenario>& info) { return std::string(info.param.name); });

// Tensors long enough for the kernels' vector loops (16 elements at a time), split across items
// mid-tensor (the update's items of 4096 elements on CPU devices, the norm's per-item ranges).
TEST(AdamW, LongTensorsMatchTorchAdamW) {
  const std::vector<Shape> shapes = {{130, 177}, {33}, {4099}, {5003, 7}};
  AdamWOptions options;
  options.weight_decay = 0.01f;
  options.max_grad_norm = 1.0f;
  std::vector<Tensor> values, grads;
  std::vector<RefParam> ref;
  std::vector<AdamW::Parameter> parameters;
  for (size_t k = 0; k < shapes.size(); ++k) {
    values.push_back(MakeTensor(Rt(), shapes[k]));
    grads.push_back(MakeTensor(Rt(), shapes[k]));
    const std::vector<float> init =
        test::RandomVector(static_cast<size_t>(DeviceParams::Numel(shapes[k])), 300 + k);
    Upload(Rt(), values[k], init);
    ref.push_back({ToDouble(init), Vec(init.size(), 0.0), Vec(init.size(), 0.0), k % 2 == 0});
    parameters.push_back({values[k], grads[k], k % 2 == 0});
  }
  AdamW adamw(Rt(), parameters, options);
  for (int step = 1; step <= 3; ++step) {
    std::vector<Vec> g;
    for (size_t k = 0; k < shapes.size(); ++k) {
      std::vector<float> h =
          test::RandomVector(static_cast<size_t>(DeviceParams::Numel(shapes[k])), 2000 * step + k);
      for (float& x : h) x *= 0.01f;  // norm ~1.4: clipped
      Upload(Rt(), grads[k], h);
      g.push_back(ToDouble(h));
    }
    const double norm = ReferenceStep(ref, g, 0.02, step, options);
    adamw.Step(0.02f);
    EXPECT_NEAR(adamw.LastGradientNorm(), norm, 1e-5 * norm);
    Vec got, want;
    for (size_t k = 0; k < shapes.size(); ++k) {
      const Vec v = ToDouble(Download(Rt(), values[k]));
      got.insert(got.end(), v.begin(), v.end());
      want.insert(want.end(), ref[k].value.begin(), ref[k].value.end());
    }
    const double e = ScaledError(got, want);
    test::Report("adamw long tensors step " + std::to_string(step), e);
    EXPECT_LE(e, 1e-6);
  }
}

// Runs `steps` steps from fixed values on fresh parameters; returns the values.
std::vector<float> RunSteps(int steps, std::vector<float>* m_out = nullptr) {
  DeviceParams dev(false);
  for (size_t k = 0; k < kShapes.size(); ++k) {
    Upload(Rt(), dev.values[k], test::RandomVector(DeviceParams::Numel(kShapes[k]), k));
    Upload(Rt(), dev.grads[k], test::RandomVector(DeviceParams::Numel(kShapes[k]), 50 + k));
  }
  AdamW adamw(Rt(), dev.Parameters());
  for (int s = 0; s < steps; ++s) adamw.Step(0.01f);
  std::vector<float> out;
  for (const Tensor& t : dev.values) {
    const std::vector<float> v = Download(Rt(), t);
    out.insert(out.end(), v.begin(), v.end());
  }
  if (m_out) {
    std::vector<float> v;
    adamw.SaveState(m_out, &v);
  }
  return out;
}

TEST(AdamW, TwoRunsAreBitwiseEqual) {
  std::vector<float> m1, m2;
  const std::vector<float> a = RunSteps(4, &m1), b = RunSteps(4, &m2);
  EXPECT_TRUE(test::BitwiseEqual(a, b));
  EXPECT_TRUE(test::BitwiseEqual(m1, m2));
}

TEST(AdamW, ResumingFromSavedStateContinuesExactly) {
  DeviceParams a(false), b(false);
  for (size_t k = 0; k < kShapes.size(); ++k) {
    const std::vector<float> init = test::RandomVector(DeviceParams::Numel(kShapes[k]), k);
    const std::vector<float> grad = test::RandomVector(DeviceParams::Numel(kShapes[k]), 9 + k);
    Upload(Rt(), a.values[k], init);
    Upload(Rt(), a.grads[k], grad);
    Upload(Rt(), b.grads[k], grad);
  }
  AdamW first(Rt(), a.Parameters());
  for (int s = 0; s < 3; ++s) first.Step(0.02f);
  std::vector<float> m, v;
  first.SaveState(&m, &v);
  for (size_t k = 0; k < kShapes.size(); ++k) CopyTensor(Rt(), a.values[k], b.values[k]);
  AdamW second(Rt(), b.Parameters());
  second.LoadState(m, v, first.step());
  first.Step(0.02f);
  second.Step(0.02f);
  EXPECT_EQ(second.step(), 4);
  for (size_t k = 0; k < kShapes.size(); ++k)
    EXPECT_TRUE(test::BitwiseEqual(Download(Rt(), a.values[k]), Download(Rt(), b.values[k])));
  EXPECT_THROW(second.LoadState(std::vector<float>(3), std::vector<float>(3), 1), Error);
}

}  // namespace
}  // namespace silk
