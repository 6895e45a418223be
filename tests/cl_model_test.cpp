// The whole SILK model on OpenCL (PoCL here): forward against the double-precision CPU model,
// the L1 loss gradient of every parameter tensor against central finite differences of that
// model, determinism, the model-file round trip, and a tiny model overfitting one batch.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "lib/compute/elementwise.h"
#include "lib/compute/loss.h"
#include "lib/compute/optimizer.h"
#include "lib/model/model_io.h"
#include "lib/model/silk_model.h"
#include "lib/util/atomic_file.h"
#include "tests/cl_harness.h"
#include "tests/model_reference.h"

namespace silk {
namespace {

using test::MatD;
using test::Rt;

ModelConfig TinyConfig(int d_in, int d_out) { return ModelConfig::Preset("tiny", d_in, d_out); }

test::ReferenceModel ReferenceOf(const SilkModel& model) {
  test::ReferenceModel ref;
  const ModelConfig& c = model.config();
  ref.d_model = c.d_model, ref.layers = c.layers, ref.heads = c.heads, ref.d_ff = c.d_ff;
  ref.d_in = c.d_in, ref.d_out = c.d_out;
  for (const auto& [name, t] : model.ExportWeights()) {
    const int64_t rows = t.shape.size() == 2 ? t.shape[0] : 1;
    const int64_t cols = t.shape.size() == 2 ? t.shape[1] : t.shape[0];
    MatD m(rows, cols);
    for (int64_t i = 0; i < rows * cols; ++i) m.data()[i] = t.data[i];
    ref.weights[name] = m;
  }
  return ref;
}

std::vector<MatD> Split(const std::vector<float>& flat, int batch, int frames, int cols) {
  std::vector<MatD> out;
  for (int b = 0; b < batch; ++b) {
    MatD m(frames, cols);
    for (int i = 0; i < frames * cols; ++i) m.data()[i] = flat[size_t(b) * frames * cols + i];
    out.push_back(m);
  }
  return out;
}

TEST(SilkModel, ForwardMatchesDoubleReferenceAndIsDeterministic) {
  const int batch = 2, frames = 7, d_in = 23, d_out = 13;
  SilkModel model(Rt(), TinyConfig(d_in, d_out));
  model.Initialize(42);
  Arena arena(Rt());
  std::vector<float> x_host;
  Tensor x = test::RandomTensor({batch * frames, d_in}, 7, &x_host);
  std::vector<float> y1 = Download(Rt(), model.Forward(arena, x, batch, frames));
  arena.Reset();
  std::vector<float> y2 = Download(Rt(), model.Forward(arena, x, batch, frames));
  EXPECT_TRUE(test::BitwiseEqual(y1, y2));

  const test::ReferenceModel ref = ReferenceOf(model);
  std::vector<double> want;
  for (const MatD& sample : Split(x_host, batch, frames, d_in)) {
    MatD y = ref.Forward(sample);
    want.insert(want.end(), y.data(), y.data() + y.size());
  }
  const double err = test::RelativeError(y1, want);
  test::Report("tiny model forward", err);
  EXPECT_LE(err, 1e-5);
}

// The L1 loss's gradient of every parameter of a tiny model against central finite differences
// of the double reference; returns the worst relative error over the tensors.
double WorstGradientError(const ModelConfig& config, int frames, const DropoutDraw& dropout = {}) {
  const int batch = 2, d_in = config.d_in, d_out = config.d_out;
  SilkModel model(Rt(), config);
  model.Initialize(3);
  Arena arena(Rt());
  std::vector<float> x_host, t_host;
  Tensor x = test::RandomTensor({batch * frames, d_in}, 11, &x_host);
  Tensor target = test::RandomTensor({batch * frames, d_out}, 12, &t_host);
  Tensor y = model.Forward(arena, x, batch, frames, dropout);
  Tensor loss = arena.Alloc({1});
  Tensor dy = arena.Alloc({batch * frames, d_out});
  const float n = float(batch * frames * d_out);
  L1LossForward(Rt(), y, target, nullptr, n, loss);
  L1LossBackward(Rt(), y, target, nullptr, n, dy);
  model.Backward(arena, dy);

  test::ReferenceModel ref = ReferenceOf(model);
  ref.dropout = dropout;
  const std::vector<MatD> inputs = Split(x_host, batch, frames, d_in);
  const std::vector<MatD> targets = Split(t_host, batch, frames, d_out);
  const double loss_ref = ref.L1Loss(inputs, targets);
  EXPECT_NEAR(Download(Rt(), loss)[0], loss_ref, 1e-5 * std::max(1.0, loss_ref));

  std::mt19937 rng(5);
  double worst = 0;
  for (const SilkModel::Parameter& p : model.parameters()) {
    const std::vector<float> grad = Download(Rt(), p.grad);
    MatD& w = ref.weights.at(p.name);
    double scale = 0;
    for (float g : grad) scale = std::max(scale, double(std::fabs(g)));
    // A few elements of every tensor (all of the small ones).
    const int samples = std::min<int>(static_cast<int>(w.size()), 6);
    double tensor_worst = 0;
    for (int s = 0; s < samples; ++s) {
      const int i = samples == int(w.size()) ? s : int(rng() % w.size());
      const double keep = w.data()[i], h = 1e-6;
      w.data()[i] = keep + h;
      const double up = ref.L1Loss(inputs, targets);
      w.data()[i] = keep - h;
      const double down = ref.L1Loss(inputs, targets);
      w.data()[i] = keep;
      const double numeric = (up - down) / (2 * h);
      tensor_worst = std::max(tensor_worst, std::fabs(numeric - grad[i]) / std::max(scale, 1e-3));
    }
    std::printf("  grad %-22s relative error %.2e\n", p.name.c_str(), tensor_worst);
    worst = std::max(worst, tensor_worst);
  }
  return worst;
}

TEST(SilkModel, L1GradientOfEveryParameterMatchesFiniteDifferences) {
  const double worst = WorstGradientError(TinyConfig(11, 6), 5);
  test::Report("tiny model L1 gradient vs finite differences (worst tensor)", worst);
  EXPECT_LE(worst, 2e-3);
}

// Training's dropout (lib/compute/dropout.h): forward and gradient against the reference with
// the same masks; an inactive draw is the plain model bit for bit; a sample's output depends
// on its rows of the step's batch, not on which forward (shard) computed it.
TEST(SilkModel, DropoutForwardAndGradientMatchTheReference) {
  const int batch = 2, frames = 7, d_in = 11, d_out = 6;
  const DropoutDraw draw{0.3, DropoutStepKey(1, 17), 21};
  const double worst = WorstGradientError(TinyConfig(d_in, d_out), frames, draw);
  test::Report("tiny model with dropout 0.3: L1 gradient vs finite differences (worst tensor)",
               worst);
  EXPECT_LE(worst, 2e-3);

  SilkModel model(Rt(), TinyConfig(d_in, d_out));
  model.Initialize(4);
  Arena arena(Rt());
  std::vector<float> x_host;
  Tensor x = test::RandomTensor({batch * frames, d_in}, 31, &x_host);
  const std::vector<float> plain = Download(Rt(), model.Forward(arena, x, batch, frames));
  arena.Reset();
  const std::vector<float> inactive =
      Download(Rt(), model.Forward(arena, x, batch, frames, DropoutDraw{0.0, 5, 3}));
  EXPECT_TRUE(test::BitwiseEqual(plain, inactive));
  arena.Reset();
  const std::vector<float> dropped = Download(Rt(), model.Forward(arena, x, batch, frames, draw));
  test::ReferenceModel ref = ReferenceOf(model);
  ref.dropout = draw;
  std::vector<double> want;
  const std::vector<MatD> samples = Split(x_host, batch, frames, d_in);
  for (int s = 0; s < batch; ++s) {
    MatD y = ref.Forward(samples[s], s);
    want.insert(want.end(), y.data(), y.data() + y.size());
  }
  const double err = test::RelativeError(dropped, want);
  test::Report("tiny model with dropout 0.3: forward", err);
  EXPECT_LE(err, 1e-5);
  double difference = 0;
  for (size_t i = 0; i < plain.size(); ++i)
    difference = std::max(difference, double(std::fabs(plain[i] - dropped[i])));
  EXPECT_GT(difference, 1e-2);

  // The second sample alone, as a shard starting at its row of the batch: the same output.
  arena.Reset();
  Tensor second = TensorOver(x.buffer, x.offset + frames * d_in, {frames, d_in});
  DropoutDraw second_draw = draw;
  second_draw.first_row += frames;
  const std::vector<float> alone =
      Download(Rt(), model.Forward(arena, second, 1, frames, second_draw));
  const std::vector<float> in_batch(dropped.begin() + frames * d_out, dropped.end());
  EXPECT_LE(test::RelativeError(alone, test::ToDouble(in_batch)), 1e-6);
}

TEST(SilkModel, KeyframePositionEmbeddingForwardAndGradientMatchTheReference) {
  ModelConfig config = TinyConfig(11, 6);
  config.keypos = true;
  SilkModel model(Rt(), config);
  int keypos_tensors = 0;
  for (const SilkModel::Parameter& p : model.parameters())
    keypos_tensors += p.name.rfind("keypos.", 0) == 0;
  EXPECT_EQ(keypos_tensors, 5);  // l1.weight, l1.bias, act.weight, l2.weight, l2.bias
  // 13 frames: the start keyframe (9) inside the window, the target the last frame.
  const double worst = WorstGradientError(config, 13);
  test::Report("tiny model with keypos: L1 gradient vs finite differences (worst tensor)", worst);
  EXPECT_LE(worst, 2e-3);
  // Forward against the reference, and the embedding is not a no-op: the same weights without
  // it give other outputs.
  model.Initialize(3);
  Arena arena(Rt());
  std::vector<float> x_host;
  Tensor x = test::RandomTensor({2 * 13, 11}, 21, &x_host);
  const std::vector<float> with = Download(Rt(), model.Forward(arena, x, 2, 13));
  const test::ReferenceModel ref = ReferenceOf(model);
  std::vector<double> want;
  for (const MatD& sample : Split(x_host, 2, 13, 11)) {
    MatD y = ref.Forward(sample);
    want.insert(want.end(), y.data(), y.data() + y.size());
  }
  const double err = test::RelativeError(with, want);
  test::Report("tiny model with keypos: forward", err);
  EXPECT_LE(err, 1e-5);
  SilkModel plain(Rt(), TinyConfig(11, 6));
  plain.ImportWeights(model.ExportWeights());  // the keypos.* tensors are left out
  arena.Reset();
  const std::vector<float> without = Download(Rt(), plain.Forward(arena, x, 2, 13));
  double difference = 0;
  for (size_t i = 0; i < with.size(); ++i)
    difference = std::max(difference, double(std::fabs(with[i] - without[i])));
  EXPECT_GT(difference, 1e-3);
}

TEST(SilkModel, WeightsExportImportGiveIdenticalOutputs) {
  const int batch = 1, frames = 9, d_in = 10, d_out = 4;
  SilkModel a(Rt(), TinyConfig(d_in, d_out)), b(Rt(), TinyConfig(d_in, d_out));
  a.Initialize(1);
  b.Initialize(2);
  b.ImportWeights(a.ExportWeights());
  Arena arena(Rt());
  Tensor x = test::RandomTensor({batch * frames, d_in}, 3);
  const std::vector<float> ya = Download(Rt(), a.Forward(arena, x, batch, frames));
  const std::vector<float> yb = Download(Rt(), b.Forward(arena, x, batch, frames));
  EXPECT_TRUE(test::BitwiseEqual(ya, yb));
  auto weights = a.ExportWeights();
  weights.erase("layers.1.f2.bias");
  EXPECT_THROW(b.ImportWeights(weights), Error);
}

TEST(SilkModel, ModelFileRoundTripGivesIdenticalOutputsAndDamageIsRefused) {
  const int batch = 2, frames = 8, d_in = 10, d_out = 4;
  SilkModel a(Rt(), TinyConfig(d_in, d_out));
  a.Initialize(17);
  Normalisation norm;
  norm.input_mean.assign(d_in, 0.5);
  norm.input_std.assign(d_in, 2.0);
  norm.output_mean.assign(d_out, -1.0);
  norm.output_std.assign(d_out, 3.0);
  const nlohmann::json skeleton = {{"joints", {{{"name", "Hips"}, {"parent", -1}}}}};
  const nlohmann::json layout = {
      {"pose_space", "root"}, {"velocity", "input"}, {"fill", "zeros"}, {"keypos", false}};
  const std::string path = test::TmpDir() + "/cl_model_roundtrip.safetensors";
  SaveModelFile(path, MakeModelFile(a, norm, skeleton, layout, 123, {{"window_offset", 5}}));

  const ModelFile loaded = LoadModelFile(path);
  EXPECT_EQ(loaded.meta.training_step, 123);
  EXPECT_EQ(loaded.meta.config.preset, "tiny");
  SilkModel b(Rt(), ConfigOf(loaded.meta));
  b.ImportWeights(loaded.tensors);
  EXPECT_EQ(NormalisationOf(loaded).output_std, norm.output_std);
  EXPECT_EQ(DataOptionsOf(loaded.meta).window_offset, 5);
  Arena arena(Rt());
  Tensor x = test::RandomTensor({batch * frames, d_in}, 4);
  const std::vector<float> ya = Download(Rt(), a.Forward(arena, x, batch, frames));
  const std::vector<float> yb = Download(Rt(), b.Forward(arena, x, batch, frames));
  EXPECT_TRUE(test::BitwiseEqual(ya, yb));

  // One flipped byte in the weights, or a cut-off file, is refused.
  std::string bytes = ReadWholeFile(path);
  std::string flipped = bytes;
  flipped[flipped.size() - 7] ^= 0x10;
  WriteFileAtomically(path, flipped);
  EXPECT_THROW(LoadModelFile(path), Error);
  WriteFileAtomically(path, bytes.substr(0, bytes.size() / 2));
  EXPECT_THROW(LoadModelFile(path), Error);
}

TEST(SilkModel, TinyModelOverfitsOneBatch) {
  const int batch = 4, frames = 16, d_in = 20, d_out = 12;
  SilkModel model(Rt(), TinyConfig(d_in, d_out));
  model.Initialize(9);
  AdamW optimiser(Rt(), model.OptimizerParameters());
  Arena arena(Rt());
  std::vector<float> x_host;
  Tensor x = test::RandomTensor({batch * frames, d_in}, 21, &x_host);
  // A target the model can represent: a fixed random linear map of the input.
  std::vector<float> map = test::RandomVector(size_t(d_in) * d_out, 22);
  std::vector<float> t_host(size_t(batch) * frames * d_out, 0.0f);
  for (int r = 0; r < batch * frames; ++r)
    for (int o = 0; o < d_out; ++o)
      for (int i = 0; i < d_in; ++i)
        t_host[size_t(r) * d_out + o] +=
            0.5f * map[size_t(o) * d_in + i] * x_host[size_t(r) * d_in + i];
  Tensor target = test::UploadTensor({batch * frames, d_out}, t_host);
  Tensor loss = MakeTensor(Rt(), {1});
  const float n = float(batch * frames * d_out);
  float first = 0, last = 0;
  for (int step = 1; step <= 300; ++step) {
    arena.Reset();
    Tensor y = model.Forward(arena, x, batch, frames);
    Tensor dy = arena.Alloc({batch * frames, d_out});
    if (step == 1 || step == 300) {
      const float value = L1LossValue(Rt(), y, target, nullptr, n, loss);
      (step == 1 ? first : last) = value;
    }
    L1LossBackward(Rt(), y, target, nullptr, n, dy);
    model.Backward(arena, dy);
    optimiser.Step(2e-3f);
    if (step == 1) arena.set_growth_allowed(false);  // the loop allocates nothing after step 1
  }
  std::printf("  overfit: loss %.4f -> %.4f after 300 steps (%.1fx)\n", first, last, first / last);
  EXPECT_LT(last, first / 10);
}

}  // namespace
}  // namespace silk
