// silk tune: runs CLBlast's tuners (Debian's clblast-utils) for the GEMM shapes of the model on one
// device, for a time budget, and writes the best parameters to the per-device tuning cache that
// every later silk run applies (lib/compute/clblast_tuning.h, docs/performance.md "Tuning").

#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "cli/command.h"
#include "cli/options.h"
#include "lib/compute/clblast_tuner.h"
#include "lib/compute/clblast_tuning.h"
#include "lib/compute/device.h"
#include "lib/eval/speed_bench.h"
#include "lib/model/silk_model.h"
#include "lib/util/atomic_file.h"
#include "lib/util/error.h"
#include "lib/util/text.h"

namespace silk::cli {

namespace {

using namespace silk::cl::tuner;  // NOLINT: the tuner driver of lib/compute/clblast_tuner.h

int Run(const Args& args) {
  namespace po = boost::program_options;
  int batch = 64, frames = 41, joints = 22;
  double budget = 300, fraction = 0.002;
  bool tune_direct = false;
  po::options_description options("options");
  AddDeviceOption(options);
  AddPresetOption(options);
  options.add_options()("batch", po::value(&batch)->default_value(batch),
                        "windows per training step")(
      "frames", po::value(&frames)->default_value(frames), "frames per window")(
      "joints", po::value(&joints)->default_value(joints), "skeleton joints J")(
      "budget-seconds", po::value(&budget)->default_value(budget),
      "total tuning time (with --direct: 80 % for the indirect kernel Xgemm, 20 % for the "
      "direct one)")(
      "direct", po::bool_switch(&tune_direct),
      "also tune XgemmDirect at the attention shape (off by default: the tuner times one tiny "
      "GEMM, which does not represent silk's batched attention products; see "
      "docs/performance.md)")(
      "fraction", po::value(&fraction)->default_value(fraction),
      "the tuners' -fraction: the share of the random search space sampled")(
      "json", "print the result as one JSON object");
  AddOutputOption(options,
                  "tuning file to write (default: the device's cache file, $SILK_TUNING_FILE or "
                  "$XDG_CACHE_HOME/silk/clblast-DEVICE.json)");
  po::positional_options_description positional;
  po::variables_map vm;
  if (!ParseOrHelp(args, "tune", "[--device NAME] [--preset small] [--budget-seconds 300]",
                   "Runs CLBlast's GEMM tuners (clblast_tuner_xgemm, clblast_tuner_xgemm_direct "
                   "from Debian's clblast-utils) at the model's GEMM shapes on the device, stops "
                   "them when the budget is spent, and writes the fastest parameters that match "
                   "the reference to the device's tuning cache, which every later silk run "
                   "applies (SILK_TUNING=off disables it).",
                   options, positional, vm)) {
    return 0;
  }
  const std::string device_selector = DeviceOption(vm), preset = PresetOption(vm);
  std::string output = OutputOption(vm, "");
  if (!(budget > 0) || !(fraction > 0) || fraction > 1)
    throw Error("--budget-seconds must be > 0 and --fraction in (0, 1]");
  const std::string xgemm_tuner = FindOnPath("clblast_tuner_xgemm");
  const std::string direct_tuner = FindOnPath("clblast_tuner_xgemm_direct");
  if (xgemm_tuner.empty() || (tune_direct && direct_tuner.empty()))
    throw Error(
        "clblast_tuner_xgemm / clblast_tuner_xgemm_direct not found on PATH: install "
        "Debian's clblast-utils (apt-get install clblast-utils)");

  ModelConfig c = BenchModelConfig(preset, joints);
  c.Validate();
  const int64_t rows = static_cast<int64_t>(batch) * frames, d = c.d_model;
  const std::vector<Shape3> projections = {
      {rows, 3 * d, d}, {rows, d, d}, {rows, c.d_ff, d}, {rows, d, c.d_ff}};
  const std::vector<Shape3> attention = {{frames, frames, c.d_head()},
                                         {frames, c.d_head(), frames},
                                         {frames, 2 * frames - 1, c.d_head()}};
  // The indirect kernel is tuned at the FFN shape (the largest share of the work), the direct
  // one at the per-head attention logits.
  const Shape3 xgemm_shape = projections[2], direct_shape = attention[0];
  double largest_attention = 0, smallest_projection = 1e300;
  for (const Shape3& s : attention) largest_attention = std::max(largest_attention, s.product());
  for (const Shape3& s : projections)
    smallest_projection = std::min(smallest_projection, s.product());
  // CLBlast runs the direct kernel when m n k < XGEMM_MIN_INDIRECT_SIZE^3: the attention
  // products stay direct, every projection goes indirect.
  size_t min_indirect = static_cast<size_t>(std::floor(std::cbrt(largest_attention))) + 1;
  if (std::pow(static_cast<double>(min_indirect), 3) > smallest_projection) min_indirect = 1;

  const cl::DeviceInfo device = cl::SelectDevice(device_selector);
  const auto [platform_index, device_index] = TunerIndices(device);
  if (output.empty()) output = TuningCachePath(device.device_name);
  if (output.empty()) throw Error("no cache folder (set HOME, XDG_CACHE_HOME or SILK_TUNING_FILE)");
  std::cerr << "silk tune: " << device.platform_name << " / " << device.device_name
            << " (tuner -platform " << platform_index << " -device " << device_index << "), preset "
            << preset << ", budget " << budget << " s\n";

  char folder_template[] = "/tmp/silk-tune-XXXXXX";
  if (!mkdtemp(folder_template)) throw Error("cannot create a temporary folder");
  const std::string folder = folder_template;
  TunerBest xgemm, direct;
  try {
    std::cerr << "silk tune: Xgemm at m " << xgemm_shape.m << " n " << xgemm_shape.n << " k "
              << xgemm_shape.k << "\n";
    xgemm = RunTuner(xgemm_tuner, ShapeArgs(xgemm_shape, platform_index, device_index, fraction),
                     folder, (tune_direct ? 0.8 : 1.0) * budget, "Xgemm");
    if (tune_direct) {
      std::cerr << "silk tune: XgemmDirect at m " << direct_shape.m << " n " << direct_shape.n
                << " k " << direct_shape.k << "\n";
      direct =
          RunTuner(direct_tuner, ShapeArgs(direct_shape, platform_index, device_index, fraction),
                   folder, 0.2 * budget, "XgemmDirect");
    }
  } catch (...) {
    std::filesystem::remove_all(folder);
    throw;
  }
  std::filesystem::remove_all(folder);
  if (xgemm.parameters.empty())
    throw Error(
        "no Xgemm configuration was measured within the budget; raise "
        "--budget-seconds (the tuner's reference run alone takes seconds)");

  TuningEntry entry;
  entry.name = "silk tune, preset " + preset;
  entry.platform_contains = device.platform_name;
  entry.device = device.device_name;
  entry.kernels["Xgemm"] = xgemm.parameters;
  if (!direct.parameters.empty()) entry.kernels["XgemmDirect"] = direct.parameters;
  entry.kernels["GemmRoutine"] = {{"XGEMM_MIN_INDIRECT_SIZE", min_indirect}};
  // Refused parameters would only show at the next run: check them now.
  ApplyClblastParameters(device.device, entry.kernels);
  const std::filesystem::path parent = std::filesystem::path(output).parent_path();
  if (!parent.empty()) std::filesystem::create_directories(parent);
  WriteFileAtomically(output, TuningFileText({entry}));

  // Which GEMM backend `--gemm auto` should use on this device: every GEMM of one training step
  // of the preset, timed with silk's CPU-device kernels and with CLBlast (with the parameters
  // just written), the faster total recorded in the entry.
  std::cerr << "silk tune: timing the preset's training-step GEMMs with both backends\n";
  BenchOptions bench;
  bench.preset = preset, bench.batch = batch, bench.frames = frames, bench.joints = joints;
  bench.repeats = 3, bench.device = device_selector, bench.sections = {"gemm"};
  bench.gemm_backends = {"cpu", "clblast"};
  std::map<std::string, double> step_seconds = StepGemmSeconds(RunBench(bench).gemms);
  entry.gemm_backend = step_seconds["cpu"] <= step_seconds["clblast"] ? "cpu" : "clblast";
  WriteFileAtomically(output, TuningFileText({entry}));
  std::cerr << "silk tune: one training step's GEMMs take " << step_seconds["cpu"] * 1e3
            << " ms with the cpu backend, " << step_seconds["clblast"] * 1e3
            << " ms with clblast: --gemm auto uses " << entry.gemm_backend << " on this device\n";
  std::cerr << "silk tune: Xgemm " << xgemm.gflops << " GFLOP/s (" << xgemm.configurations
            << " configurations), XgemmDirect " << direct.gflops << " GFLOP/s ("
            << direct.configurations << "), XGEMM_MIN_INDIRECT_SIZE " << min_indirect << "; wrote "
            << output << "\n";
  if (vm.count("json")) {
    nlohmann::json j = {{"file", output},
                        {"device", device.device_name},
                        {"platform", device.platform_name},
                        {"xgemm_gflops", xgemm.gflops},
                        {"xgemm_configurations", xgemm.configurations},
                        {"direct_gflops", direct.gflops},
                        {"direct_configurations", direct.configurations},
                        {"kernels", entry.kernels},
                        {"gemm", entry.gemm_backend},
                        {"gemm_step_seconds", step_seconds}};
    std::cout << j.dump() << "\n";
  }
  return 0;
}

const Registration kRegistration{
    "tune", "tune CLBlast's GEMM kernels for a device and cache the parameters", &Run};

}  // namespace

}  // namespace silk::cli
