#include "lib/compute/optimizer.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

namespace silk {
namespace {

constexpr const char* kFile = "optimizer.cl";
constexpr size_t kSumSquaresGroup = 256;  // optimizer.cl's SUMSQ_GROUP (passed as a #define)
constexpr size_t kSumSquaresGroups = 64;  // work-groups per parameter group (fixed: deterministic)
// Elements per work-item of adamw_step (one segment search per item instead of per element).
// Elements per adamw_step item. CPU devices: one item per work-group, enough elements for its
// vector loop and still hundreds of items for the small preset's 3.3 M parameters (16 per item
// in groups of 256 took 11 ms of a small step, 4096 in groups of 1: see docs/performance.md).
// GPUs: 16 per item in groups of 256, many items.
constexpr size_t kCpuAdamwChunk = 4096, kGpuAdamwChunk = 16;

template <typename T>
cl::Buffer UploadVector(const cl::Runtime& rt, const std::vector<T>& host) {
  cl::Buffer buffer(rt.context(), host.size() * sizeof(T), CL_MEM_READ_ONLY);
  rt.queue().Write(buffer, 0, host.size() * sizeof(T), host.data());
  return buffer;
}

void FillZero(const cl::Runtime& rt, const cl::Buffer& buffer) {
  const float zero = 0.0f;
  SILK_CL_CHECK(clEnqueueFillBuffer(rt.queue().get(), buffer.get(), &zero, sizeof(float), 0,
                                    buffer.bytes(), 0, nullptr, nullptr));
}

}  // namespace

double NoamLearningRate(double factor, int d_model, int64_t step, int64_t warmup) {
  if (d_model <= 0 || warmup <= 0) throw Error("Noam schedule: d_model and warmup must be > 0");
  if (step <= 0) return 0.0;
  const double s = static_cast<double>(step);
  return factor / std::sqrt(static_cast<double>(d_model)) *
         std::min(1.0 / std::sqrt(s), s * std::pow(static_cast<double>(warmup), -1.5));
}

double CooldownFactor(int64_t step, int64_t steps, int64_t cooldown) {
  if (cooldown < 0) throw Error("cooldown: the number of steps must not be negative");
  const int64_t left = steps - step + 1;  // this update and the ones after it
  if (cooldown == 0 || left >= cooldown) return 1.0;
  return left <= 0 ? 0.0 : static_cast<double>(left) / static_cast<double>(cooldown);
}

AdamW::AdamW(const cl::Runtime& rt, std::vector<Parameter> parameters, AdamWOptions options)
    : rt_(&rt),
      options_(options),
      chunk_(rt.device().type == "CPU" ? kCpuAdamwChunk : kGpuAdamwChunk),
      defines_("#define SUMSQ_GROUP " + std::to_string(kSumSquaresGroup) +
               "\n#define ADAMW_CHUNK " + std::to_string(chunk_) + "\n") {
  if (parameters.empty()) throw Error("AdamW: no parameters");
  struct Pending {
    cl::Buffer values, grads;
    std::vector<uint32_t> starts{0}, value_offsets, grad_offsets;
    std::vector<uint8_t> decays;
  };
  std::vector<Pending> pending;
  for (const Parameter& p : parameters) {
    if (!p.value.contiguous() || !p.grad.contiguous() || p.value.numel() != p.grad.numel())
      throw Error("AdamW: parameter " + p.value.ShapeString() + " and gradient " +
                  p.grad.ShapeString() + " must be contiguous and of one size");
    auto it = std::find_if(pending.begin(), pending.end(), [&](const Pending& g) {
      return g.values.get() == p.value.buffer.get() && g.grads.get() == p.grad.buffer.get();
    });
    if (it == pending.end()) {
      pending.push_back({p.value.buffer, p.grad.buffer, {0}, {}, {}, {}});
      it = pending.end() - 1;
    }
    const int64_t end = static_cast<int64_t>(it->starts.back()) + p.value.numel();
    if (end > std::numeric_limits<uint32_t>::max() / 2)
      throw Error("AdamW: more than 2^31 parameters in one buffer");
    it->starts.push_back(static_cast<uint32_t>(end));
    it->value_offsets.push_back(static_cast<uint32_t>(p.value.offset));
    it->grad_offsets.push_back(static_cast<uint32_t>(p.grad.offset));
    it->decays.push_back(p.decay ? 1 : 0);
  }
  for (const Pending& g : pending) {
    Group group;
    group.values = g.values;
    group.grads = g.grads;
    group.segments = static_cast<uint32_t>(g.decays.size());
    group.total = g.starts.back();
    group.state_offset = static_cast<uint32_t>(total_);
    group.starts = UploadVector(rt, g.starts);
    group.value_offsets = UploadVector(rt, g.value_offsets);
    group.grad_offsets = UploadVector(rt, g.grad_offsets);
    group.decays = UploadVector(rt, g.decays);
    total_ += group.total;
    groups_.push_back(group);
  }
  // The moments are laid out group by group; remember where each parameter's moments live so
  // that SaveState/LoadState use the constructor's order.
  for (const Parameter& p : parameters) {
    int64_t state = 0;
    for (size_t gi = 0; gi < groups_.size(); ++gi) {
      const Pending& g = pending[gi];
      for (size_t s = 0; s < g.decays.size(); ++s)
        if (g.values.get() == p.value.buffer.get() && g.grads.get() == p.grad.buffer.get() &&
            g.value_offsets[s] == p.value.offset && g.grad_offsets[s] == p.grad.offset)
          state = groups_[gi].state_offset + g.starts[s];
    }
    state_ranges_.push_back({state, p.value.numel()});
  }
  m_ = cl::Buffer(rt.context(), static_cast<size_t>(total_) * sizeof(float));
  v_ = cl::Buffer(rt.context(), static_cast<size_t>(total_) * sizeof(float));
  FillZero(rt, m_);
  FillZero(rt, v_);
  partials_ = cl::Buffer(rt.context(), groups_.size() * kSumSquaresGroups * sizeof(float));
  sum_squares_ = cl::Buffer(rt.context(), sizeof(float));
  FillZero(rt, sum_squares_);
}

void AdamW::Step(float lr) {
  const cl::Runtime& rt = *rt_;
  ++step_;
  const float max_norm = options_.max_grad_norm;
  {
    cl::Kernel partial = rt.GetKernel(kFile, "sum_squares_partial", defines_);
    for (size_t gi = 0; gi < groups_.size(); ++gi) {
      const Group& g = groups_[gi];
      partial.SetArgs(g.grads, g.starts, g.grad_offsets, g.segments, g.total, partials_,
                      static_cast<cl_uint>(gi * kSumSquaresGroups));
      rt.LaunchGroups(partial, kSumSquaresGroups, kSumSquaresGroup);
    }
    cl::Kernel final_sum = rt.GetKernel(kFile, "sum_partials", defines_);
    final_sum.SetArgs(partials_, static_cast<cl_uint>(groups_.size() * kSumSquaresGroups),
                      sum_squares_);
    rt.LaunchGroups(final_sum, 1, kSumSquaresGroup);
  }
  // torch.optim.AdamW: python-double bias corrections, float tensor arithmetic.
  const double t = static_cast<double>(step_);
  const double bias1 = 1.0 - std::pow(static_cast<double>(options_.beta1), t);
  const double bias2 = 1.0 - std::pow(static_cast<double>(options_.beta2), t);
  const float step_size = static_cast<float>(lr / bias1);
  const float bias2_sqrt = static_cast<float>(std::sqrt(bias2));
  const float decay_factor =
      static_cast<float>(1.0 - static_cast<double>(lr) * options_.weight_decay);
  cl::Kernel update = rt.GetKernel(kFile, "adamw_step", defines_);
  for (const Group& g : groups_) {
    update.SetArgs(g.values, g.grads, m_, v_, g.starts, g.value_offsets, g.grad_offsets, g.decays,
                   g.segments, g.total, g.state_offset, sum_squares_, max_norm, options_.beta1,
                   options_.beta2, options_.eps, decay_factor, step_size, bias2_sqrt);
    const size_t items = (g.total + chunk_ - 1) / chunk_;
    if (chunk_ == kCpuAdamwChunk)
      rt.LaunchGroups(update, items, 1);
    else
      rt.Launch1D(update, items);
  }
}

float AdamW::LastGradientNorm() const {
  float sum = 0.0f;
  rt_->queue().Read(sum_squares_, 0, sizeof(float), &sum);
  return std::sqrt(sum);
}

void AdamW::SaveState(std::vector<float>* m, std::vector<float>* v) const {
  std::vector<float> flat_m(static_cast<size_t>(total_)), flat_v(static_cast<size_t>(total_));
  rt_->queue().Read(m_, 0, flat_m.size() * sizeof(float), flat_m.data());
  rt_->queue().Read(v_, 0, flat_v.size() * sizeof(float), flat_v.data());
  m->clear();
  v->clear();
  for (const StateRange& r : state_ranges_) {
    m->insert(m->end(), flat_m.begin() + r.start, flat_m.begin() + r.start + r.count);
    v->insert(v->end(), flat_v.begin() + r.start, flat_v.begin() + r.start + r.count);
  }
}

void AdamW::LoadState(const std::vector<float>& m, const std::vector<float>& v, int64_t step) {
  if (static_cast<int64_t>(m.size()) != total_ || static_cast<int64_t>(v.size()) != total_ ||
      step < 0)
    throw Error("AdamW: optimiser state of " + std::to_string(m.size()) + "/" +
                std::to_string(v.size()) + " values does not match " + std::to_string(total_) +
                " parameters");
  std::vector<float> flat_m(m.size()), flat_v(v.size());
  size_t pos = 0;
  for (const StateRange& r : state_ranges_) {
    std::copy(m.begin() + pos, m.begin() + pos + r.count, flat_m.begin() + r.start);
    std::copy(v.begin() + pos, v.begin() + pos + r.count, flat_v.begin() + r.start);
    pos += static_cast<size_t>(r.count);
  }
  rt_->queue().Write(m_, 0, flat_m.size() * sizeof(float), flat_m.data());
  rt_->queue().Write(v_, 0, flat_v.size() * sizeof(float), flat_v.data());
  step_ = step;
}

}  // namespace silk
