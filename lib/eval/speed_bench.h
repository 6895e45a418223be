#pragma once

// Speed measurements of the SILK model on random data (silk bench, docs/performance.md): GEMM
// throughput at the model's real shapes, forward, training step, fill latency and device memory.
// Every time is the median of `repeats` runs after one warm-up run, and every run ends with the
// queue finished (clFinish), so the times are those of the work, not of enqueueing it.

#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "lib/model/silk_model.h"
#include "lib/windows/layout.h"

namespace silk {

struct BenchOptions {
  std::string preset = "small";  // tiny, small or paper
  int batch = 64;
  int frames = 41;
  int joints = 22;  // the widths: BenchModelConfig
  int repeats = 5;
  // The train section's dropout probability (lib/compute/dropout.h; 0 = none, the design's).
  double dropout = 0;
  std::string device;  // cl::SelectDevice selector
  // The measurements to make, a subset of {"gemm", "forward", "train", "fill"}; empty = all.
  // (One section alone is what a per-kernel profiler such as POCL_TRACING=cq should see.)
  std::vector<std::string> sections;
  // An OpenCL queue with CL_QUEUE_PROFILING_ENABLE, so that a tracer (POCL_TRACING=text, see
  // bench/profile) records start and end times of every kernel.
  bool profiling = false;
  // CLBlast kernel parameters to use instead of its database's, for tuning experiments: each
  // "Kernel:NAME=VALUE,NAME=VALUE..." (e.g. "GemmRoutine:XGEMM_MIN_INDIRECT_SIZE=64"), passed to
  // clblast::OverrideParameters for this device and single precision. CLBlast wants every
  // parameter of the kernel named.
  std::vector<std::string> clblast_overrides;
  // GEMM backends the gemm section measures every shape with ("cpu", "clblast"); the other
  // sections use the runtime's backend (--gemm / SILK_GEMM / auto, lib/compute/gemm.h).
  std::vector<std::string> gemm_backends = {"cpu", "clblast"};
};

// One GEMM the model runs in a training step: C (m, n) = op(A) (m, k) * op(B) (k, n), `batch`
// times, with A stored (k, m) when transpose_a and B stored (n, k) when transpose_b, as the
// layers call it (e.g. "ffn1" is y = x W^T, "ffn1.dx" dy W, "ffn1.dw" dy^T x).
struct GemmMeasurement {
  std::string name;
  int64_t batch = 1, m = 0, n = 0, k = 0;
  bool transpose_a = false, transpose_b = false;
  int per_step = 1;  // calls of this shape in one training step (all layers)
  // One call (median), per backend measured ("cpu", "clblast").
  std::map<std::string, double> seconds;
  double flops() const { return 2.0 * batch * m * n * k; }
  double gflops(const std::string& backend) const { return flops() / seconds.at(backend) * 1e-9; }
  std::string op() const;  // "NT": x W^T, "NN", "TN"
};

struct BenchResult {
  BenchOptions options;
  ModelConfig config;
  std::string device_name, platform_name;
  std::string gemm_backend;  // the backend of the forward/train/fill sections
  // Where the CLBlast kernel parameters came from (ClblastTuning::Describe,
  // lib/compute/clblast_tuning.h), before any --clblast overrides.
  std::string clblast_tuning;
  int64_t parameter_count = 0;
  std::vector<GemmMeasurement> gemms;
  // Medians of the repeats; negative when the section was not run.
  double forward_seconds = -1;     // batch x frames, input already on the device
  double train_step_seconds = -1;  // forward + L1 loss + backward + AdamW step
  double fill_1_seconds = -1;      // 1 window: upload + forward + download
  double fill_batch_seconds = -1;  // `fill_batch_windows` windows the same way
  // The minimum of the same repeats: the statistic the PyTorch reference reports, which
  // bench/compare sets against it.
  double forward_min_seconds = -1, train_step_min_seconds = -1, fill_1_min_seconds = -1,
         fill_batch_min_seconds = -1;
  int fill_batch_windows = 64;
  // Device memory: the arena's reserved bytes + parameters, gradients and the two Adam moments
  // (4 floats per parameter) + the input/target/loss buffers of the benchmark.
  int64_t arena_reserved_bytes = 0, arena_high_water_bytes = 0, parameter_state_bytes = 0,
          io_bytes = 0;
  int64_t peak_device_bytes() const {
    return arena_reserved_bytes + parameter_state_bytes + io_bytes;
  }
  // Train-step throughput derived from train_step_seconds.
  double train_samples_per_second() const;
  // Model FLOPs of one training step's GEMMs (forward 1x, backward 2x) and the rate achieved.
  double train_step_gemm_flops = 0;
  // The device's float FMA rate measured in the same run (cl_kernels/peak.cl; with the train
  // section), in FLOP/s: what train_step_gemm_flops / train_step_seconds is set against.
  double fma_peak_flops = 0;
};

// The feature layout of the shipped model (models/silk-small-lafan1.safetensors): root-space
// poses, input velocities, zero-filled gaps and the known-mask columns.
DataOptions ShippedDataOptions();
// The model silk bench and silk tune time: `preset`'s sizes at the shipped model's widths for
// `joints` joints, d_in = InputFeatureCount and d_out = OutputFeatureCount (lib/windows/layout.h)
// of ShippedDataOptions: 411 and 202 for LaFAN1's 22. Throws silk::Error for an unknown preset.
ModelConfig BenchModelConfig(const std::string& preset, int joints);

// The FMA peak's loop (cl_kernels/peak.cl): `items` work-items, each `iterations` rounds of
// kFmaPeakChains independent float16 chains acc = fma(acc, scale, shift) from acc = 1e-3 (item +
// chain) in every lane; returns each item's sum over its chains and lanes. FmaPeakFlops counts
// the floating-point operations of such a run. 24 chains of 16 floats keep two AVX-512 FMA
// units busy through a 4-cycle latency and leave registers for the loop.
inline constexpr int kFmaPeakChains = 24;
std::vector<float> FmaPeakRun(const cl::Runtime& rt, int items, int iterations,
                              float scale = 0.999f, float shift = 1e-3f);
double FmaPeakFlops(int items, int iterations);

// Every GEMM of one training step of `config` with `batch` windows of `frames` frames: the
// Linear layers' forward (x W^T) and backward (dy W, dy^T x) products and the attention's, in
// the layers' calling conventions, `per_step` counting the calls of each shape.
std::vector<GemmMeasurement> StepGemms(const ModelConfig& config, int64_t batch, int64_t frames);

// Backend -> seconds of all GEMMs of one training step: the sum of per_step x one call.
std::map<std::string, double> StepGemmSeconds(const std::vector<GemmMeasurement>& gemms);

// Throws silk::Error for bad options (unknown preset or section, sizes < 1).
// Throws silk::Error (one line, naming the option) for options RunBench cannot run.
void CheckBenchOptions(const BenchOptions& options);
BenchResult RunBench(const BenchOptions& options);

// One JSON object: options, config, device, "gemm": [...], the times in seconds, memory bytes.
nlohmann::json BenchJson(const BenchResult& result);

// A human-readable table (several lines, newline-terminated).
std::string BenchTable(const BenchResult& result);

}  // namespace silk
