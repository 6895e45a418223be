// The option groups several commands share (cli/options.h).

#include "cli/options.h"

#include "lib/model/model_config.h"
#include "lib/util/error.h"

namespace silk::cli {

namespace po = boost::program_options;

void AddDeviceOption(po::options_description& options) {
  options.add_options()("device", po::value<std::string>(),
                        "OpenCL device: a case-insensitive substring of its platform or device "
                        "name (default: $SILK_DEVICE, else the first GPU, else the first CPU; "
                        "silk devices lists them)");
}

std::string DeviceOption(const po::variables_map& vm) {
  return vm.count("device") ? vm["device"].as<std::string>() : std::string();
}

void AddPresetOption(po::options_description& options) {
  options.add_options()("preset", po::value<std::string>()->default_value("small"),
                        "model sizes: tiny (d_model 64, 2 layers), small (256, 4) or paper "
                        "(1024, 6)");
}

std::string PresetOption(const po::variables_map& vm) {
  const std::string preset = vm.count("preset") ? vm["preset"].as<std::string>() : "small";
  try {
    ModelConfig::Preset(preset, 1, 1);
  } catch (const Error& e) {
    throw Error(std::string("--preset: ") + e.what());
  }
  return preset;
}

void AddOutputOption(po::options_description& options, const std::string& help) {
  options.add_options()("output,o", po::value<std::string>(), help.c_str())(
      "out", po::value<std::string>(), "the same as -o/--output");
}

std::optional<std::string> GivenOutput(const po::variables_map& vm) {
  if (vm.count("output") && vm.count("out"))
    throw Error("-o/--output and --out exclude each other");
  if (vm.count("output")) return vm["output"].as<std::string>();
  if (vm.count("out")) return vm["out"].as<std::string>();
  return std::nullopt;
}

std::string OutputOption(const po::variables_map& vm, const std::string& fallback) {
  return GivenOutput(vm).value_or(fallback);
}

}  // namespace silk::cli
