#pragma once

// The SILK Transformer (../shared/spec/silk-design.md section 1), assembled from the layers of
// lib/: Linear d_in -> d_model; L pre-LayerNorm encoder layers (h += MHA(LN(h)),
// h += FFN(LN(h))); a final LayerNorm; Linear d_model -> d_out. The relative-position table is
// computed once per forward and shared by every layer. The arithmetic and the tensor names are
// those of ../shared/bench/torch_reference.py, so silk weights load into that PyTorch module.
//
// All parameters live in one flat value buffer and all gradients in one flat gradient buffer:
// zeroing the gradients is one fill and AdamW is one launch. Activations come from an Arena
// that the caller rewinds once per step (nothing is allocated after the first step).

#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "lib/compute/attention.h"
#include "lib/compute/device.h"
#include "lib/compute/dropout.h"
#include "lib/compute/optimizer.h"
#include "lib/compute/tensor.h"
#include "lib/model/model_config.h"
#include "lib/model/model_file.h"

namespace silk {

class SilkModel {
 public:
  struct Parameter {
    std::string name;  // torch name, e.g. "layers.0.qkv.weight"
    Tensor value, grad;
    bool decay;  // weight matrices get weight decay; biases, norms and the PReLU slope do not
  };

  SilkModel(const cl::Runtime& rt, const ModelConfig& config);

  const ModelConfig& config() const { return config_; }
  const std::vector<Parameter>& parameters() const { return parameters_; }
  int64_t parameter_count() const { return parameter_count_; }
  // Every value / every gradient: the flat buffers, parameter_count() floats from offset 0.
  Tensor flat_values() const { return TensorOver(values_, 0, {parameter_count_}); }
  Tensor flat_gradients() const { return TensorOver(grads_, 0, {parameter_count_}); }
  // The parameters in AdamW's form (one flat buffer, so one launch).
  std::vector<AdamW::Parameter> OptimizerParameters() const;

  // torch's default initialisation (Linear U(+-1/sqrt(fan_in)), LayerNorm 1/0, PReLU 0.25),
  // deterministic for a seed.
  void Initialize(uint64_t seed);

  // input (batch*frames, d_in) contiguous; returns (batch*frames, d_out) from `arena`. The
  // activations the backward needs stay in `arena` until it is rewound. With an active
  // `dropout` (training only), each sublayer's output (attention and feed-forward, bias
  // included) is dropped before it joins the residual stream; layer l's two sites are 2l and
  // 2l + 1 (DropoutDraw::SiteKey). The backward uses the same draw.
  Tensor Forward(Arena& arena, const Tensor& input, int batch, int frames,
                 const DropoutDraw& dropout = {});
  // d_output as Forward's output. Overwrites every parameter gradient (no need to zero).
  void Backward(Arena& arena, const Tensor& d_output);

  // Host copies of all parameters by torch name, and back (shapes checked, names must match).
  std::map<std::string, HostTensor> ExportWeights() const;
  void ImportWeights(const std::map<std::string, HostTensor>& weights);

 private:
  // The model's tensors, one struct used twice: the parameters (w_) and their gradients (g_),
  // views of the two flat buffers values_ and grads_ at the same offsets. (The relative-position
  // table holds its own pair, relative_.w and relative_.g.)
  struct LayerWeights {
    Tensor ln1_w, ln1_b, qkv_w, qkv_b, o_w, o_b, ln2_w, ln2_b, f1_w, f1_b, f2_w, f2_b;
  };
  struct Weights {
    Tensor inp_w, inp_b;
    Tensor kp1_w, kp1_b, kp_act_w, kp2_w, kp2_b;  // --keypos only
    std::vector<LayerWeights> layers;
    Tensor lnf_w, lnf_b, out_w, out_b;
  };
  // What one layer's forward keeps for its backward (arena tensors).
  struct LayerActivations {
    // ff_act = ReLU(f1(ln2)); the pre-activation is not kept (ff_act > 0 is its mask).
    Tensor h_in, ln1, ln1_mean, ln1_rstd, qkv, attended, h_mid, ln2, ln2_mean, ln2_rstd, ff_act;
  };

  void AddParameter(const std::string& name, const Shape& shape, bool decay, Tensor* value,
                    Tensor* grad);

  const cl::Runtime* rt_;
  ModelConfig config_;
  cl::Buffer values_, grads_;
  Tensor zero_bias_;  // (d_model) zeros: the fused LayerNorm's bias once dropout has added it
  std::vector<Parameter> parameters_;
  std::vector<std::pair<Tensor*, Tensor*>> bindings_;  // member tensors to bind, ctor only
  int64_t parameter_count_ = 0;

  Weights w_, g_;
  RelativePositionTable relative_;
  std::vector<RelativeAttention> attention_;

  // The last forward.
  int batch_ = 0, frames_ = 0;
  DropoutDraw dropout_;
  Tensor input_, d_table_, final_in_, final_ln_, final_mean_, final_rstd_;
  Tensor kp_in_, kp_pre_, kp_act_;  // keypos: (rows, 2) positions, l1 output, PReLU output
  std::vector<LayerActivations> acts_;
};

}  // namespace silk
