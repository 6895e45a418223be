#include "lib/model/silk_model.h"

#include <cmath>
#include <random>

#include "lib/compute/activation.h"
#include "lib/compute/elementwise.h"
#include "lib/compute/layernorm.h"
#include "lib/compute/linear.h"
#include "lib/util/error.h"
#include "lib/windows/layout.h"

namespace silk {

namespace {

// Each parameter starts on a 64-float (256-byte) boundary of the flat buffers.
constexpr int64_t kParameterAlignment = 64;

int64_t ElementCount(const Shape& shape) {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

}  // namespace

SilkModel::SilkModel(const cl::Runtime& rt, const ModelConfig& config)
    : rt_(&rt), config_(config), relative_(rt, (config.Validate(), config.d_head())) {
  const int d = config_.d_model;
  w_.layers.resize(config_.layers);
  g_.layers.resize(config_.layers);
  for (int l = 0; l < config_.layers; ++l) attention_.emplace_back(rt, config_.heads);

  // First the layout (names, shapes, offsets), then the two flat buffers.
  AddParameter("inp.weight", {d, config_.d_in}, true, &w_.inp_w, &g_.inp_w);
  AddParameter("inp.bias", {d}, false, &w_.inp_b, &g_.inp_b);
  const int dh = config_.d_head();
  AddParameter("rel.l1.weight", {dh, 1}, true, &relative_.w.l1_weight, &relative_.g.l1_weight);
  AddParameter("rel.l1.bias", {dh}, false, &relative_.w.l1_bias, &relative_.g.l1_bias);
  AddParameter("rel.act.weight", {1}, false, &relative_.w.prelu_weight, &relative_.g.prelu_weight);
  AddParameter("rel.l2.weight", {dh, dh}, true, &relative_.w.l2_weight, &relative_.g.l2_weight);
  AddParameter("rel.l2.bias", {dh}, false, &relative_.w.l2_bias, &relative_.g.l2_bias);
  if (config_.keypos) {
    AddParameter("keypos.l1.weight", {d, 2}, true, &w_.kp1_w, &g_.kp1_w);
    AddParameter("keypos.l1.bias", {d}, false, &w_.kp1_b, &g_.kp1_b);
    AddParameter("keypos.act.weight", {1}, false, &w_.kp_act_w, &g_.kp_act_w);
    AddParameter("keypos.l2.weight", {d, d}, true, &w_.kp2_w, &g_.kp2_w);
    AddParameter("keypos.l2.bias", {d}, false, &w_.kp2_b, &g_.kp2_b);
  }
  for (int l = 0; l < config_.layers; ++l) {
    const std::string p = "layers." + std::to_string(l) + ".";
    LayerWeights& lw = w_.layers[l];
    LayerWeights& lg = g_.layers[l];
    AddParameter(p + "ln1.weight", {d}, false, &lw.ln1_w, &lg.ln1_w);
    AddParameter(p + "ln1.bias", {d}, false, &lw.ln1_b, &lg.ln1_b);
    AddParameter(p + "ln2.weight", {d}, false, &lw.ln2_w, &lg.ln2_w);
    AddParameter(p + "ln2.bias", {d}, false, &lw.ln2_b, &lg.ln2_b);
    AddParameter(p + "qkv.weight", {3 * d, d}, true, &lw.qkv_w, &lg.qkv_w);
    AddParameter(p + "qkv.bias", {3 * d}, false, &lw.qkv_b, &lg.qkv_b);
    AddParameter(p + "o.weight", {d, d}, true, &lw.o_w, &lg.o_w);
    AddParameter(p + "o.bias", {d}, false, &lw.o_b, &lg.o_b);
    AddParameter(p + "f1.weight", {config_.d_ff, d}, true, &lw.f1_w, &lg.f1_w);
    AddParameter(p + "f1.bias", {config_.d_ff}, false, &lw.f1_b, &lg.f1_b);
    AddParameter(p + "f2.weight", {d, config_.d_ff}, true, &lw.f2_w, &lg.f2_w);
    AddParameter(p + "f2.bias", {d}, false, &lw.f2_b, &lg.f2_b);
  }
  AddParameter("ln.weight", {d}, false, &w_.lnf_w, &g_.lnf_w);
  AddParameter("ln.bias", {d}, false, &w_.lnf_b, &g_.lnf_b);
  AddParameter("out.weight", {config_.d_out, d}, true, &w_.out_w, &g_.out_w);
  AddParameter("out.bias", {config_.d_out}, false, &w_.out_b, &g_.out_b);

  const size_t bytes = static_cast<size_t>(parameter_count_) * sizeof(float);
  values_ = cl::Buffer(rt.context(), bytes);
  grads_ = cl::Buffer(rt.context(), bytes);
  // AddParameter recorded offsets and shapes; now every parameter becomes a view of the buffers.
  for (size_t i = 0; i < parameters_.size(); ++i) {
    Parameter& p = parameters_[i];
    p.value = TensorOver(values_, p.value.offset, p.value.shape_vector());
    p.grad = TensorOver(grads_, p.grad.offset, p.grad.shape_vector());
    *bindings_[i].first = p.value;
    *bindings_[i].second = p.grad;
  }
  bindings_.clear();
  Zero(*rt_, TensorOver(grads_, 0, {parameter_count_}));
  zero_bias_ = MakeTensor(rt, {d});
  Zero(*rt_, zero_bias_);
  Initialize(0);
}

void SilkModel::AddParameter(const std::string& name, const Shape& shape, bool decay, Tensor* value,
                             Tensor* grad) {
  bindings_.emplace_back(value, grad);
  Parameter p;
  p.name = name;
  p.decay = decay;
  // Placeholder tensors carrying shape and offset only; bound to the buffers in the ctor.
  p.value.rank = p.grad.rank = static_cast<int>(shape.size());
  for (size_t i = 0; i < shape.size(); ++i) p.value.shape[i] = p.grad.shape[i] = shape[i];
  p.value.offset = p.grad.offset = parameter_count_;
  parameters_.push_back(p);
  const int64_t n = ElementCount(shape);
  parameter_count_ += (n + kParameterAlignment - 1) / kParameterAlignment * kParameterAlignment;
}

std::vector<AdamW::Parameter> SilkModel::OptimizerParameters() const {
  std::vector<AdamW::Parameter> out;
  for (const Parameter& p : parameters_) out.push_back({p.value, p.grad, p.decay});
  return out;
}

void SilkModel::Initialize(uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<float> host(static_cast<size_t>(parameter_count_), 0.0f);
  for (const Parameter& p : parameters_) {
    const int64_t n = p.value.numel();
    float* dst = host.data() + p.value.offset;
    const std::string& name = p.name;
    auto ends_with = [&](const char* suffix) {
      const std::string s(suffix);
      return name.size() >= s.size() && name.compare(name.size() - s.size(), s.size(), s) == 0;
    };
    const bool is_norm = name.rfind("ln.", 0) == 0 || name.find(".ln") != std::string::npos;
    if (name == "rel.act.weight" || name == "keypos.act.weight") {
      dst[0] = 0.25f;
    } else if (is_norm) {
      for (int64_t i = 0; i < n; ++i) dst[i] = ends_with(".weight") ? 1.0f : 0.0f;
    } else {
      // A Linear's weight (out, in) and bias (out) share the bound 1/sqrt(in).
      const std::string base = name.substr(0, name.rfind('.'));
      int64_t fan_in = 1;
      for (const Parameter& q : parameters_)
        if (q.name == base + ".weight") fan_in = q.value.shape[1];
      std::uniform_real_distribution<double> u(-1.0 / std::sqrt(double(fan_in)),
                                               1.0 / std::sqrt(double(fan_in)));
      for (int64_t i = 0; i < n; ++i) dst[i] = static_cast<float>(u(rng));
    }
  }
  Upload(*rt_, TensorOver(values_, 0, {parameter_count_}), host);
}

Tensor SilkModel::Forward(Arena& arena, const Tensor& input, int batch, int frames,
                          const DropoutDraw& dropout) {
  const int64_t rows = int64_t{batch} * frames;
  const int d = config_.d_model;
  RequireShape(input, {rows, config_.d_in}, "SilkModel::Forward", "input");
  batch_ = batch;
  frames_ = frames;
  input_ = input;
  dropout_ = dropout;
  // A sublayer's output (x W^T in `branch`, its bias `lin_bias`): with dropout, the bias is
  // added and the sum dropped here, and the residual step adds no bias; else the residual step
  // adds the bias.
  auto sublayer_bias = [&](const Tensor& branch, const Tensor& lin_bias, int site) {
    if (!dropout_.active()) return lin_bias;
    BiasDropoutForward(*rt_, branch, lin_bias, dropout_, dropout_.SiteKey(site));
    return zero_bias_;
  };

  const Tensor table = relative_.Forward(arena, frames, &d_table_);
  // The residual stream h, each step fused with the LayerNorm that reads it: h = GEMM + bias
  // (+ the residual) and LN(h) in one kernel (BiasResidualLayerNormForward).
  Tensor h = arena.Alloc({rows, d});
  LinearNoBiasForward(*rt_, input, w_.inp_w, h);
  Tensor embedding;
  if (config_.keypos) {
    // Raw (i - start keyframe, target - i) of every frame; the target is the window's last frame.
    std::vector<float> positions(static_cast<size_t>(rows) * 2);
    for (int64_t r = 0; r < rows; ++r) {
      const int i = static_cast<int>(r % frames);
      positions[2 * r] = static_cast<float>(i - kAnchorFrame);
      positions[2 * r + 1] = static_cast<float>(frames - 1 - i);
    }
    kp_in_ = arena.Alloc({rows, 2});
    Upload(*rt_, kp_in_, positions);
    kp_pre_ = arena.Alloc({rows, d});
    LinearForward(*rt_, kp_in_, w_.kp1_w, w_.kp1_b, kp_pre_);
    kp_act_ = arena.Alloc({rows, d});
    PreluForward(*rt_, kp_pre_, w_.kp_act_w, kp_act_);
    embedding = arena.Alloc({rows, d});
    LinearForward(*rt_, kp_act_, w_.kp2_w, w_.kp2_b, embedding);
  }
  // h (holding x W^T) += lin_bias (+ residual); returns LN(h) and its saved statistics.
  auto stream_norm = [&](const Tensor& stream, const Tensor& lin_bias, const Tensor* residual,
                         const Tensor& gain, const Tensor& beta, Tensor* mean, Tensor* rstd) {
    Tensor normed = arena.Alloc({rows, d});
    *mean = arena.Alloc({rows});
    *rstd = arena.Alloc({rows});
    BiasResidualLayerNormForward(*rt_, stream, lin_bias, residual, gain, beta, normed, *mean,
                                 *rstd);
    return normed;
  };

  acts_.resize(config_.layers);
  const Tensor* pending_residual = config_.keypos ? &embedding : nullptr;
  Tensor pending_bias = w_.inp_b;
  for (int l = 0; l < config_.layers; ++l) {
    const LayerWeights& lw = w_.layers[l];
    LayerActivations& a = acts_[l];
    a.h_in = h;
    a.ln1 = stream_norm(h, pending_bias, pending_residual, lw.ln1_w, lw.ln1_b, &a.ln1_mean,
                        &a.ln1_rstd);
    a.qkv = arena.Alloc({rows, 3 * d});
    LinearForward(*rt_, a.ln1, lw.qkv_w, lw.qkv_b, a.qkv);
    a.attended = attention_[l].Forward(arena, a.qkv, table, batch);
    // h_mid = h_in + o(attended) (dropped in training), and ln2 = LN(h_mid).
    a.h_mid = arena.Alloc({rows, d});
    LinearNoBiasForward(*rt_, a.attended, lw.o_w, a.h_mid);
    a.ln2 = stream_norm(a.h_mid, sublayer_bias(a.h_mid, lw.o_b, 2 * l), &a.h_in, lw.ln2_w, lw.ln2_b,
                        &a.ln2_mean, &a.ln2_rstd);
    a.ff_act = arena.Alloc({rows, config_.d_ff});
    LinearReluForward(*rt_, a.ln2, lw.f1_w, lw.f1_b, a.ff_act);
    // h_out = h_mid + f2(ff_act) (dropped in training): its bias (unless dropout added it) and
    // residual go with the next LayerNorm.
    h = arena.Alloc({rows, d});
    LinearNoBiasForward(*rt_, a.ff_act, lw.f2_w, h);
    pending_bias = sublayer_bias(h, lw.f2_b, 2 * l + 1);
    pending_residual = &a.h_mid;
  }
  final_in_ = h;
  final_ln_ = stream_norm(h, pending_bias, pending_residual, w_.lnf_w, w_.lnf_b, &final_mean_,
                          &final_rstd_);
  Tensor out = arena.Alloc({rows, config_.d_out});
  LinearForward(*rt_, final_ln_, w_.out_w, w_.out_b, out);
  return out;
}

void SilkModel::Backward(Arena& arena, const Tensor& d_output) {
  const int64_t rows = int64_t{batch_} * frames_;
  const int d = config_.d_model;
  RequireShape(d_output, {rows, config_.d_out}, "SilkModel::Backward", "d_output");
  // The relative table is the one parameter set several layers feed: its gradient accumulates.
  Zero(*rt_, TensorOver(grads_, 0, {parameter_count_}));

  Tensor d_ln = arena.Alloc({rows, d});
  LinearBackward(*rt_, final_ln_, w_.out_w, d_output, &d_ln, g_.out_w, g_.out_b);
  Tensor dh = arena.Alloc({rows, d});
  LayerNormBackward(*rt_, final_in_, w_.lnf_w, final_mean_, final_rstd_, d_ln, &dh, g_.lnf_w,
                    g_.lnf_b);

  Tensor d_ff = arena.Alloc({rows, config_.d_ff});
  Tensor d_attended = arena.Alloc({rows, d});
  // The gradient of a sublayer's output: the residual stream's, through the forward's dropout.
  const Tensor d_kept = dropout_.active() ? arena.Alloc({rows, d}) : Tensor();
  auto sublayer_gradient = [&](const Tensor& d_stream, int site) {
    if (!dropout_.active()) return d_stream;
    DropoutBackward(*rt_, d_stream, d_kept, dropout_, dropout_.SiteKey(site));
    return d_kept;
  };
  for (int l = config_.layers - 1; l >= 0; --l) {
    const LayerWeights& lw = w_.layers[l];
    const LayerWeights& lg = g_.layers[l];
    LayerActivations& a = acts_[l];
    // h_out = h_mid + f2(relu(f1(ln2(h_mid)))): dh is d h_out, and becomes d h_mid.
    LinearBackward(*rt_, a.ff_act, lw.f2_w, sublayer_gradient(dh, 2 * l + 1), &d_ff, lg.f2_w,
                   lg.f2_b);
    LinearReluBackward(*rt_, a.ln2, lw.f1_w, a.ff_act, d_ff, d_ff, &d_ln, lg.f1_w, lg.f1_b);
    LayerNormBackward(*rt_, a.h_mid, lw.ln2_w, a.ln2_mean, a.ln2_rstd, d_ln, &dh, lg.ln2_w,
                      lg.ln2_b, /*accumulate=*/true);
    // h_mid = h_in + o(attention(qkv(ln1(h_in)))): dh becomes d h_in.
    LinearBackward(*rt_, a.attended, lw.o_w, sublayer_gradient(dh, 2 * l), &d_attended, lg.o_w,
                   lg.o_b);
    Arena::Mark scratch = arena.mark();
    Tensor d_qkv = attention_[l].Backward(arena, d_attended, d_table_);
    LinearBackward(*rt_, a.ln1, lw.qkv_w, d_qkv, &d_ln, lg.qkv_w, lg.qkv_b);
    arena.Rewind(scratch);
    LayerNormBackward(*rt_, a.h_in, lw.ln1_w, a.ln1_mean, a.ln1_rstd, d_ln, &dh, lg.ln1_w, lg.ln1_b,
                      /*accumulate=*/true);
  }
  LinearBackward(*rt_, input_, w_.inp_w, dh, nullptr, g_.inp_w, g_.inp_b);
  if (config_.keypos) {
    // h = inp(x) + l2(PReLU(l1(positions))): the embedding's output gradient is dh too.
    Tensor d_act = arena.Alloc({rows, d});
    LinearBackward(*rt_, kp_act_, w_.kp2_w, dh, &d_act, g_.kp2_w, g_.kp2_b);
    Tensor d_pre = arena.Alloc({rows, d});
    PreluBackward(*rt_, kp_pre_, w_.kp_act_w, d_act, &d_pre, g_.kp_act_w);
    LinearBackward(*rt_, kp_in_, w_.kp1_w, d_pre, nullptr, g_.kp1_w, g_.kp1_b);
  }
  relative_.Backward(arena, d_table_);
}

std::map<std::string, HostTensor> SilkModel::ExportWeights() const {
  const std::vector<float> all = Download(*rt_, TensorOver(values_, 0, {parameter_count_}));
  std::map<std::string, HostTensor> out;
  for (const Parameter& p : parameters_) {
    const auto begin = all.begin() + p.value.offset;
    out[p.name] =
        HostTensor(p.value.shape_vector(), std::vector<float>(begin, begin + p.value.numel()));
  }
  return out;
}

void SilkModel::ImportWeights(const std::map<std::string, HostTensor>& weights) {
  std::vector<float> all(static_cast<size_t>(parameter_count_), 0.0f);
  for (const Parameter& p : parameters_) {
    auto it = weights.find(p.name);
    if (it == weights.end()) throw Error("model weights lack tensor '" + p.name + "'");
    if (it->second.shape != p.value.shape_vector())
      throw Error("model tensor '" + p.name + "' has " +
                  std::to_string(it->second.element_count()) +
                  " values in another shape, expected " + p.value.ShapeString());
    std::copy(it->second.data.begin(), it->second.data.end(), all.begin() + p.value.offset);
  }
  Upload(*rt_, TensorOver(values_, 0, {parameter_count_}), all);
}

}  // namespace silk
