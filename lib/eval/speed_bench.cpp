#include "lib/eval/speed_bench.h"

#include <clblast.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <random>
#include <sstream>
#include <unordered_map>

#include "lib/compute/clblast_tuning.h"
#include "lib/compute/dropout.h"
#include "lib/compute/gemm.h"
#include "lib/compute/loss.h"
#include "lib/compute/optimizer.h"
#include "lib/util/error.h"
#include "lib/util/text.h"

namespace silk {

namespace {

using Clock = std::chrono::steady_clock;

const std::vector<std::string> kSections = {"gemm", "forward", "train", "fill"};
constexpr int kFillBatchWindows = 64;
// A GEMM repeat runs the call this long at least, so that a 0.1 ms call is timed reliably.
constexpr double kMinGemmRepeatSeconds = 0.05;

double Median(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  const size_t n = values.size();
  return n % 2 ? values[n / 2] : 0.5 * (values[n / 2 - 1] + values[n / 2]);
}

struct Timing {
  double median, minimum;
};

// One warm-up call, then the median and the minimum over `repeats` of (time of `inner` calls +
// Finish) / inner.
template <typename F>
Timing TimeRepeats(const cl::Runtime& rt, int repeats, int inner, F&& run) {
  run();
  rt.Finish();
  std::vector<double> times;
  for (int r = 0; r < repeats; ++r) {
    const auto start = Clock::now();
    for (int i = 0; i < inner; ++i) run();
    rt.Finish();
    times.push_back(std::chrono::duration<double>(Clock::now() - start).count() / inner);
  }
  return {Median(times), *std::min_element(times.begin(), times.end())};
}

std::vector<float> RandomValues(int64_t n, std::mt19937& rng) {
  std::normal_distribution<float> normal(0.0f, 1.0f);
  std::vector<float> v(static_cast<size_t>(n));
  for (float& x : v) x = normal(rng);
  return v;
}

Tensor RandomTensor(const cl::Runtime& rt, const Shape& shape, std::mt19937& rng) {
  Tensor t = MakeTensor(rt, shape);
  Upload(rt, t, RandomValues(t.numel(), rng));
  return t;
}

// Times one GEMM shape with each of `backends` (the runtime's backend is restored after).
void MeasureGemm(cl::Runtime& rt, GemmMeasurement& g, const std::vector<std::string>& backends,
                 int repeats, std::mt19937& rng) {
  const bool batched = g.batch > 1;
  auto stored = [&](int64_t rows, int64_t cols) {
    return batched ? Shape{g.batch, rows, cols} : Shape{rows, cols};
  };
  Tensor a = RandomTensor(rt, g.transpose_a ? stored(g.k, g.m) : stored(g.m, g.k), rng);
  Tensor b = RandomTensor(rt, g.transpose_b ? stored(g.n, g.k) : stored(g.k, g.n), rng);
  Tensor c = MakeTensor(rt, stored(g.m, g.n));
  const Transpose ta = g.transpose_a ? Transpose::kYes : Transpose::kNo;
  const Transpose tb = g.transpose_b ? Transpose::kYes : Transpose::kNo;
  auto call = [&] {
    if (batched)
      GemmBatched(rt, ta, tb, 1.0f, a, b, 0.0f, c);
    else
      Gemm(rt, ta, tb, 1.0f, a, b, 0.0f, c);
  };
  const cl::GemmBackend previous = rt.gemm_backend();
  for (const std::string& name : backends) {
    rt.set_gemm_backend(cl::ResolveGemmBackend(rt.device(), name));
    // Warm-up (compiles the kernels the first time) and a probe for the inner count.
    call();
    rt.Finish();
    const auto start = Clock::now();
    call();
    rt.Finish();
    const double probe = std::chrono::duration<double>(Clock::now() - start).count();
    const int inner =
        std::clamp(static_cast<int>(std::ceil(kMinGemmRepeatSeconds / probe)), 1, 200);
    g.seconds[name] = TimeRepeats(rt, repeats, inner, call).median;
  }
  rt.set_gemm_backend(previous);
}

constexpr double kPeakLaunchSeconds = 0.05;

// The device's float FMA rate in FLOP/s: the best of `repeats` (at least 5) launches of the register-only
// loop (FmaPeakRun), each about kPeakLaunchSeconds long, over 16 items per compute unit.
double MeasureFmaPeak(const cl::Runtime& rt, int repeats) {
  const int items = static_cast<int>(std::max<cl_uint>(1, rt.device().compute_units) * 16);
  auto seconds = [&](int iterations) {
    const auto start = Clock::now();
    FmaPeakRun(rt, items, iterations);
    return std::chrono::duration<double>(Clock::now() - start).count();
  };
  seconds(64);  // compiles and warms up
  const int probe = 4096;
  const double probe_seconds = std::max(seconds(probe), 1e-6);
  const int iterations = static_cast<int>(
      std::clamp(probe * kPeakLaunchSeconds / probe_seconds, double{probe}, 1e9));
  double best = 0;
  for (int r = 0; r < std::max(repeats, 5); ++r) best = std::max(best, 1.0 / seconds(iterations));
  return best * FmaPeakFlops(items, iterations);
}

// Multiply-adds x 2 of the GEMMs of one forward (the relative-position table's tiny MLP aside).
double ForwardGemmFlops(const ModelConfig& c, int64_t batch, int64_t frames) {
  const double rows = static_cast<double>(batch * frames), d = c.d_model, t = frames;
  const double bh = static_cast<double>(batch) * c.heads, dh = c.d_head();
  const double per_layer = 2 * rows * d * (3 * d + d + 2.0 * c.d_ff)  // projections
                           + 2 * bh * t * t * dh * 2                  // q.k^T and p.v
                           + 2 * bh * t * (2 * t - 1) * dh;           // q.R^T
  return c.layers * per_layer + 2 * rows * (c.d_in * d + d * c.d_out);
}

bool Wanted(const BenchOptions& o, const std::string& section) {
  return o.sections.empty() ||
         std::find(o.sections.begin(), o.sections.end(), section) != o.sections.end();
}

std::string Milliseconds(double seconds) {
  if (seconds < 0) return "-";
  char text[32];
  std::snprintf(text, sizeof text, "%.3f ms", seconds * 1e3);
  return text;
}

std::string MiB(int64_t bytes) {
  char text[32];
  std::snprintf(text, sizeof text, "%.1f MiB", static_cast<double>(bytes) / (1 << 20));
  return text;
}

void ApplyClblastOverride(const cl::Runtime& rt, const std::string& text) {
  const size_t colon = text.find(':');
  if (colon == std::string::npos || colon == 0)
    throw Error("--clblast '" + text + "': expected Kernel:NAME=VALUE,...");
  const std::string kernel = text.substr(0, colon);
  std::unordered_map<std::string, size_t> parameters;
  std::stringstream in(text.substr(colon + 1));
  std::string item;
  while (std::getline(in, item, ',')) {
    const size_t eq = item.find('=');
    size_t value = 0, used = 0;
    try {
      if (eq != std::string::npos) value = std::stoul(item.substr(eq + 1), &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (eq == std::string::npos || eq == 0 || used == 0 || used != item.size() - eq - 1)
      throw Error("--clblast '" + text + "': bad parameter '" + item + "'");
    parameters[item.substr(0, eq)] = value;
  }
  const clblast::StatusCode status =
      clblast::OverrideParameters(rt.device_id(), kernel, clblast::Precision::kSingle, parameters);
  if (status != clblast::StatusCode::kSuccess)
    throw Error("--clblast '" + text +
                "': CLBlast OverrideParameters failed with "
                "status " +
                std::to_string(static_cast<int>(status)) + " (-2048 = a parameter is missing)");
}

}  // namespace

std::vector<float> FmaPeakRun(const cl::Runtime& rt, int items, int iterations, float scale,
                              float shift) {
  cl::Kernel kernel = rt.GetKernel("peak.cl", "fma_peak",
                                   "#define PEAK_CHAINS " + std::to_string(kFmaPeakChains) + "\n");
  Tensor out = MakeTensor(rt, {int64_t{items}});
  kernel.SetArgs(iterations, scale, shift, out.buffer);
  rt.queue().Enqueue(kernel, {static_cast<size_t>(items)}, {1});
  return Download(rt, out);  // waits for the kernel
}

double FmaPeakFlops(int items, int iterations) {
  return double{1} * items * iterations * kFmaPeakChains * 16 * 2;
}

std::vector<GemmMeasurement> StepGemms(const ModelConfig& c, int64_t batch, int64_t frames) {
  const int64_t rows = batch * frames, d = c.d_model, bh = batch * c.heads, dh = c.d_head();
  const int64_t t = frames, n_rel = 2 * frames - 1;
  std::vector<GemmMeasurement> list;
  auto add = [&](const std::string& name, int64_t b, int64_t m, int64_t n, int64_t k, bool ta,
                 bool tb, int per_step) {
    GemmMeasurement g;
    g.name = name, g.batch = b, g.m = m, g.n = n, g.k = k;
    g.transpose_a = ta, g.transpose_b = tb, g.per_step = per_step;
    list.push_back(g);
  };
  // Linear (out, in): forward y = x W^T, backward dx = dy W and dW = dy^T x.
  auto linear = [&](const std::string& name, int64_t out, int64_t in, int count, bool dx) {
    add(name, 1, rows, out, in, false, true, count);
    if (dx) add(name + ".dx", 1, rows, in, out, false, false, count);
    add(name + ".dw", 1, out, in, rows, true, false, count);
  };
  linear("input", d, c.d_in, 1, false);
  linear("qkv", 3 * d, d, c.layers, true);
  linear("out", d, d, c.layers, true);
  linear("ffn1", c.d_ff, d, c.layers, true);
  linear("ffn2", d, c.d_ff, c.layers, true);
  linear("output", c.d_out, d, 1, true);
  // Attention per (window, head), and the relative-position term q R^T over all rows.
  add("attention_qk", bh, t, t, dh, false, true, c.layers);
  add("attention_qr", 1, bh * t, n_rel, dh, false, true, c.layers);
  add("attention_pv", bh, t, dh, t, false, false, c.layers);
  add("attention_dp", bh, t, t, dh, false, true, c.layers);
  add("attention_dv", bh, t, dh, t, true, false, c.layers);
  add("attention_dq", bh, t, dh, t, false, false, c.layers);
  add("attention_dq_r", 1, bh * t, dh, n_rel, false, false, c.layers);
  add("attention_dk", bh, t, dh, t, true, false, c.layers);
  add("attention_dr", 1, n_rel, dh, bh * t, true, false, c.layers);
  return list;
}

std::map<std::string, double> StepGemmSeconds(const std::vector<GemmMeasurement>& gemms) {
  std::map<std::string, double> total;
  for (const GemmMeasurement& g : gemms)
    for (const auto& [backend, seconds] : g.seconds) total[backend] += g.per_step * seconds;
  return total;
}

std::string GemmMeasurement::op() const {
  return std::string(transpose_a ? "T" : "N") + (transpose_b ? "T" : "N");
}

double BenchResult::train_samples_per_second() const {
  return train_step_seconds > 0 ? options.batch / train_step_seconds : 0.0;
}

DataOptions ShippedDataOptions() {
  DataOptions options;
  options.known_mask = true;
  return options;
}

ModelConfig BenchModelConfig(const std::string& preset, int joints) {
  const DataOptions data = ShippedDataOptions();
  return ModelConfig::Preset(preset, InputFeatureCount(joints, data),
                             OutputFeatureCount(joints, data));
}

void CheckBenchOptions(const BenchOptions& options) {
  ModelConfig::Preset(options.preset, 1, 1);  // throws for an unknown preset
  if (options.batch < 1 || options.frames < 1 || options.joints < 1 || options.repeats < 1)
    throw Error("--batch, --frames, --joints and --repeats must be at least 1");
  RequireDropoutOption(options.dropout);
  for (const std::string& s : options.sections)
    if (std::find(kSections.begin(), kSections.end(), s) == kSections.end())
      throw Error("unknown section '" + s + "' (expected gemm, forward, train, fill)");
}

BenchResult RunBench(const BenchOptions& options) {
  CheckBenchOptions(options);
  BenchResult result;
  result.options = options;
  result.config = BenchModelConfig(options.preset, options.joints);
  const ModelConfig& c = result.config;
  c.Validate();
  const int64_t batch = options.batch, frames = options.frames, rows = batch * frames;
  result.fill_batch_windows = kFillBatchWindows;
  result.train_step_gemm_flops = 3 * ForwardGemmFlops(c, batch, frames);

  cl::Runtime rt(options.device, options.profiling);
  result.device_name = rt.device().device_name;
  result.platform_name = rt.device().platform_name;
  result.gemm_backend = cl::GemmBackendName(rt.gemm_backend());
  // The tuned parameters first, so that --clblast overrides replace them.
  result.clblast_tuning = EnsureClblastTuning(rt.device()).Describe(rt.device().device_name);
  for (const std::string& o : options.clblast_overrides) ApplyClblastOverride(rt, o);
  std::mt19937 rng(1234);

  if (Wanted(options, "gemm")) {
    for (const std::string& name : options.gemm_backends)
      cl::ResolveGemmBackend(rt.device(), name);  // refuses unknown names before measuring
    result.gemms = StepGemms(c, batch, frames);
    for (GemmMeasurement& g : result.gemms)
      MeasureGemm(rt, g, options.gemm_backends, options.repeats, rng);
  }

  const bool model_needed =
      Wanted(options, "forward") || Wanted(options, "train") || Wanted(options, "fill");
  if (!model_needed) return result;

  SilkModel model(rt, c);
  model.Initialize(1);
  AdamW optimiser(rt, model.OptimizerParameters());
  for (const SilkModel::Parameter& p : model.parameters())
    result.parameter_count += p.value.numel();
  // Values and gradients are flat buffers with each tensor 64-float aligned; the moments not.
  result.parameter_state_bytes =
      (2 * model.parameter_count() + 2 * optimiser.parameter_count()) * int64_t{sizeof(float)};
  const int64_t io_rows = std::max<int64_t>(rows, kFillBatchWindows * frames);
  Tensor inputs = RandomTensor(rt, {io_rows, c.d_in}, rng);
  Tensor targets = RandomTensor(rt, {rows, c.d_out}, rng);
  Tensor loss = MakeTensor(rt, {1});
  result.io_bytes = (inputs.numel() + targets.numel() + 1) * int64_t{sizeof(float)};
  Arena arena(rt);
  const Tensor x = TensorOver(inputs.buffer, 0, {rows, c.d_in});
  const float normaliser = static_cast<float>(rows * c.d_out);

  if (Wanted(options, "forward")) {
    const Timing t = TimeRepeats(rt, options.repeats, 1, [&] {
      arena.Reset();
      model.Forward(arena, x, options.batch, options.frames);
    });
    result.forward_seconds = t.median;
    result.forward_min_seconds = t.minimum;
  }
  if (Wanted(options, "train")) {
    result.fma_peak_flops = MeasureFmaPeak(rt, options.repeats);
    int64_t step = 0;  // each repeat draws its own dropout masks, as training's steps do
    const Timing t = TimeRepeats(rt, options.repeats, 1, [&] {
      arena.Reset();
      const DropoutDraw dropout{options.dropout, DropoutStepKey(1, step++), 0};
      const Tensor y = model.Forward(arena, x, options.batch, options.frames, dropout);
      L1LossForward(rt, y, targets, nullptr, normaliser, loss);
      const Tensor dy = arena.Alloc({rows, c.d_out});
      L1LossBackward(rt, y, targets, nullptr, normaliser, dy);
      model.Backward(arena, dy);
      optimiser.Step(1e-4f);
    });
    result.train_step_seconds = t.median;
    result.train_step_min_seconds = t.minimum;
  }
  if (Wanted(options, "fill")) {
    auto fill = [&](int windows) {
      const int64_t n = int64_t{windows} * frames;
      const Tensor in = TensorOver(inputs.buffer, 0, {n, c.d_in});
      const std::vector<float> host = RandomValues(n * c.d_in, rng);
      return TimeRepeats(rt, options.repeats, 1, [&] {
        arena.Reset();
        Upload(rt, in, host);
        const Tensor y = model.Forward(arena, in, windows, options.frames);
        const std::vector<float> out = Download(rt, y);
        if (out.empty()) throw Error("empty fill output");
      });
    };
    rt.set_weights_frozen(true);  // as silk fill: the weights are packed once
    const Timing one = fill(1), many = fill(kFillBatchWindows);
    result.fill_1_seconds = one.median;
    result.fill_1_min_seconds = one.minimum;
    result.fill_batch_seconds = many.median;
    result.fill_batch_min_seconds = many.minimum;
    rt.set_weights_frozen(false);
  }
  result.arena_reserved_bytes = static_cast<int64_t>(arena.reserved_bytes());
  result.arena_high_water_bytes = static_cast<int64_t>(arena.high_water_bytes());
  return result;
}

nlohmann::json BenchJson(const BenchResult& r) {
  const ModelConfig& c = r.config;
  nlohmann::json gemms = nlohmann::json::array();
  for (const GemmMeasurement& g : r.gemms) {
    nlohmann::json gflops = nlohmann::json::object();
    for (const auto& [backend, seconds] : g.seconds) gflops[backend] = g.gflops(backend);
    gemms.push_back({{"name", g.name},
                     {"batch", g.batch},
                     {"m", g.m},
                     {"n", g.n},
                     {"k", g.k},
                     {"op", g.op()},
                     {"per_step", g.per_step},
                     {"seconds", g.seconds},
                     {"gflops", gflops}});
  }
  auto seconds = [](double s) { return s < 0 ? nlohmann::json(nullptr) : nlohmann::json(s); };
  nlohmann::json j = {
      {"preset", c.preset},
      {"config",
       {{"d_model", c.d_model},
        {"layers", c.layers},
        {"heads", c.heads},
        {"d_ff", c.d_ff},
        {"d_in", c.d_in},
        {"d_out", c.d_out}}},
      {"batch", r.options.batch},
      {"frames", r.options.frames},
      {"joints", r.options.joints},
      {"repeats", r.options.repeats},
      {"dropout", r.options.dropout},
      {"statistic", "median"},
      {"clblast_overrides", r.options.clblast_overrides},
      {"clblast_tuning", r.clblast_tuning},
      {"device", r.device_name},
      {"platform", r.platform_name},
      {"gemm_backend", r.gemm_backend},
      {"params", r.parameter_count},
      {"gemm", gemms},
      {"forward_seconds", seconds(r.forward_seconds)},
      {"forward_min_seconds", seconds(r.forward_min_seconds)},
      {"train_step_seconds", seconds(r.train_step_seconds)},
      {"train_step_min_seconds", seconds(r.train_step_min_seconds)},
      {"train_samples_per_second",
       r.train_step_seconds > 0 ? nlohmann::json(r.train_samples_per_second()) : nullptr},
      {"train_step_gemm_gflop", r.train_step_gemm_flops * 1e-9},
      {"train_step_effective_gflops",
       r.train_step_seconds > 0
           ? nlohmann::json(r.train_step_gemm_flops * 1e-9 / r.train_step_seconds)
           : nullptr},
      {"fma_peak_gflops", r.fma_peak_flops > 0 ? nlohmann::json(r.fma_peak_flops * 1e-9) : nullptr},
      {"train_step_peak_fraction",
       r.train_step_seconds > 0 && r.fma_peak_flops > 0
           ? nlohmann::json(r.train_step_gemm_flops / r.train_step_seconds / r.fma_peak_flops)
           : nullptr},
      {"fill_1_seconds", seconds(r.fill_1_seconds)},
      {"fill_1_min_seconds", seconds(r.fill_1_min_seconds)},
      {"fill_batch_windows", r.fill_batch_windows},
      {"fill_batch_seconds", seconds(r.fill_batch_seconds)},
      {"fill_batch_min_seconds", seconds(r.fill_batch_min_seconds)},
      {"memory",
       {{"arena_reserved_bytes", r.arena_reserved_bytes},
        {"arena_high_water_bytes", r.arena_high_water_bytes},
        {"parameter_state_bytes", r.parameter_state_bytes},
        {"io_bytes", r.io_bytes},
        {"peak_device_bytes", r.peak_device_bytes()}}},
  };
  return j;
}

std::string BenchTable(const BenchResult& r) {
  const ModelConfig& c = r.config;
  std::ostringstream out;
  char line[512];
  std::snprintf(line, sizeof line,
                "silk bench: preset %s (d_model %d, layers %d, heads %d, d_ff %d, d_in %d, "
                "d_out %d), %lld parameters\n",
                c.preset.c_str(), c.d_model, c.layers, c.heads, c.d_ff, c.d_in, c.d_out,
                static_cast<long long>(r.parameter_count));
  out << line;
  std::snprintf(line, sizeof line,
                "device %s / %s; batch %d x %d frames%s; median (and minimum) of %d after a "
                "warm-up\n\n",
                r.platform_name.c_str(), r.device_name.c_str(), r.options.batch, r.options.frames,
                r.options.dropout > 0
                    ? (", training with dropout " + ShortNumber(r.options.dropout)).c_str()
                    : "",
                r.options.repeats);
  out << line;
  if (!r.gemms.empty()) {
    // One column pair (time, GFLOP/s) per backend measured, and each shape's share of the step.
    std::snprintf(line, sizeof line, "%-15s %2s %5s %6s %5s %6s %5s", "gemm", "op", "batch", "m",
                  "n", "k", "calls");
    out << line;
    for (const std::string& b : r.options.gemm_backends) {
      std::snprintf(line, sizeof line, " %11s %8s", (b + " time").c_str(), "GFLOP/s");
      out << line;
    }
    out << "\n";
    for (const GemmMeasurement& g : r.gemms) {
      std::snprintf(line, sizeof line, "%-15s %2s %5lld %6lld %5lld %6lld %5d", g.name.c_str(),
                    g.op().c_str(), static_cast<long long>(g.batch), static_cast<long long>(g.m),
                    static_cast<long long>(g.n), static_cast<long long>(g.k), g.per_step);
      out << line;
      for (const std::string& b : r.options.gemm_backends) {
        std::snprintf(line, sizeof line, " %11s %8.1f", Milliseconds(g.seconds.at(b)).c_str(),
                      g.gflops(b));
        out << line;
      }
      out << "\n";
    }
    out << "all GEMMs of one training step:";
    std::map<std::string, double> step_seconds = StepGemmSeconds(r.gemms);
    for (const std::string& b : r.options.gemm_backends)
      out << " " << b << " " << Milliseconds(step_seconds[b]);
    out << "\n\n";
  }
  auto row = [&](const char* what, double seconds, double minimum, const std::string& extra = "") {
    if (seconds < 0) return;
    std::snprintf(line, sizeof line, "%-26s %14s  (min %s)  %s\n", what,
                  Milliseconds(seconds).c_str(), Milliseconds(minimum).c_str(), extra.c_str());
    out << line;
  };
  row("forward", r.forward_seconds, r.forward_min_seconds);
  if (r.train_step_seconds > 0) {
    char extra[160];
    const double rate = r.train_step_gemm_flops / r.train_step_seconds;
    std::snprintf(extra, sizeof extra, "%.0f samples/s, %.1f GFLOP/s of GEMM work (%.0f %% of the FMA peak)",
                  r.train_samples_per_second(), rate * 1e-9, 100 * rate / r.fma_peak_flops);
    row("train step", r.train_step_seconds, r.train_step_min_seconds, extra);
    std::snprintf(line, sizeof line,
                  "%-26s %8.1f GFLOP/s  (a register-only float16 FMA loop on the device, this run; "
                  "%.1f GFLOP of GEMM work per step)\n",
                  "FMA peak", r.fma_peak_flops * 1e-9, r.train_step_gemm_flops * 1e-9);
    out << line;
  }
  row("fill, 1 window", r.fill_1_seconds, r.fill_1_min_seconds);
  const std::string fill_batch = "fill, " + std::to_string(r.fill_batch_windows) + " windows";
  row(fill_batch.c_str(), r.fill_batch_seconds, r.fill_batch_min_seconds);
  if (r.parameter_count > 0) {
    std::snprintf(line, sizeof line,
                  "peak device memory %s (arena %s reserved, %s high water; parameters + "
                  "gradients + Adam moments %s; inputs %s)\n",
                  MiB(r.peak_device_bytes()).c_str(), MiB(r.arena_reserved_bytes).c_str(),
                  MiB(r.arena_high_water_bytes).c_str(), MiB(r.parameter_state_bytes).c_str(),
                  MiB(r.io_bytes).c_str());
    out << line;
  }
  return out.str();
}

}  // namespace silk
