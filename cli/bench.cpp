// silk bench: speed of the model on random data (GEMMs at the model's shapes, forward, training
// step, fill latency, device memory); see docs/performance.md.

#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "cli/command.h"
#include "cli/options.h"
#include "lib/eval/speed_bench.h"

namespace silk::cli {

namespace {

std::vector<std::string> SplitCommas(const std::string& text) {
  std::vector<std::string> parts;
  std::stringstream in(text);
  std::string part;
  while (std::getline(in, part, ','))
    if (!part.empty()) parts.push_back(part);
  return parts;
}

int Run(const Args& args) {
  namespace po = boost::program_options;
  BenchOptions o;
  std::string only;
  po::options_description options("options");
  AddPresetOption(options);
  options.add_options()("batch", po::value(&o.batch)->default_value(o.batch),
                        "windows per training step")(
      "frames", po::value(&o.frames)->default_value(o.frames), "frames per window")(
      "joints", po::value(&o.joints)->default_value(o.joints),
      "skeleton joints J: the model has the shipped model's input and output widths for J "
      "joints (411 and 202 for 22)")(
      "repeats", po::value(&o.repeats)->default_value(o.repeats),
      "timed runs per measurement after one warm-up; the median is reported")(
      "dropout", po::value(&o.dropout)->default_value(0.0),
      "dropout probability of the training step (as silk train --dropout; 0 = none)")(
      "only", po::value(&only)->default_value(""),
      "comma-separated subset of gemm,forward,train,fill (default: all)");
  AddDeviceOption(options);
  options.add_options()(
      "profiling", po::bool_switch(&o.profiling),
      "create the queue with profiling enabled (for POCL_TRACING=text; see bench/profile)")(
      "clblast", po::value(&o.clblast_overrides)->composing(),
      "Kernel:NAME=VALUE,... CLBlast parameters instead of its defaults (tuning experiments; "
      "repeatable), e.g. GemmRoutine:XGEMM_MIN_INDIRECT_SIZE=64")(
      "gemm-backends", po::value<std::string>()->default_value("cpu,clblast"),
      "comma-separated GEMM backends the gemm section measures each shape with")(
      "json", "print one JSON object instead of a table");
  po::positional_options_description positional;
  AddGemmOption(options);
  po::variables_map vm;
  if (!ParseOrHelp(args, "bench", "[--preset small] [--batch 64] [--repeats 5] [--json]",
                   "Measures on random data: GEMM GFLOP/s at the model's shapes, forward time, "
                   "training-step time (forward + L1 + backward + AdamW) with its GEMM rate "
                   "beside the device's FMA peak measured in the same run, fill latency for 1 "
                   "and 64 windows (upload + forward + download) and peak device memory. Each "
                   "time is the median of --repeats runs after a warm-up.",
                   options, positional, vm)) {
    return 0;
  }
  o.preset = PresetOption(vm);
  o.device = DeviceOption(vm);
  o.sections = SplitCommas(only);
  o.gemm_backends = SplitCommas(vm["gemm-backends"].as<std::string>());
  CheckBenchOptions(o);  // bad options: the error line alone, before the progress line
  std::cerr << "silk bench: measuring preset " << o.preset << " (the first run compiles "
            << "kernels)\n";
  const BenchResult result = RunBench(o);
  std::cerr << "silk bench: " << result.clblast_tuning
            << "; GEMM backend of the model: " << result.gemm_backend << "\n";
  if (vm.count("json")) {
    std::cout << BenchJson(result).dump() << "\n";
  } else {
    std::cout << BenchTable(result);
  }
  return 0;
}

const Registration kRegistration{"bench", "measure GEMM, forward, training-step and fill speed",
                                 &Run};

}  // namespace

}  // namespace silk::cli
