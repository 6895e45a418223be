// The option groups several commands share (cli/options.h).

#include "cli/options.h"

#include "cli/command.h"
#include "dataio/mirror.h"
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

void AddFillMethodOptions(po::options_description& options, bool with_blend) {
  options.add_options()(
      "end-correction", po::value<std::string>()->default_value("on"),
      "on | off: the model's output shifted to meet the frames it is given (its error at the "
      "start keyframe, the keys and the target, faded in and out across the gap), or the raw "
      "output (docs/fill.md)")(
      "mirror-average", po::value<std::string>()->default_value("auto"),
      "auto | on | off: also fill every gap mirrored left/right and average the two fills "
      "(twice the model's work; auto: when the rig is left/right symmetric; a gap with a given "
      "root path is filled once)");
  if (with_blend)
    options.add_options()(
        "interpolation-blend", po::value<std::string>()->default_value("on"),
        "on | off: the model file's blend towards interpolation for short gaps without keys or "
        "a root path, when it has one (silk blend), or the model alone");
}

FillMethod FillMethodOptions(const po::variables_map& vm) {
  FillMethod method;
  const std::string end_correction = vm["end-correction"].as<std::string>();
  CheckChoice("end-correction", end_correction, {"on", "off"});
  method.end_correction = end_correction == "on";
  method.mirror_average =
      ParseMirrorMode(vm["mirror-average"].as<std::string>(), "--mirror-average");
  if (vm.count("interpolation-blend")) {
    const std::string blend = vm["interpolation-blend"].as<std::string>();
    CheckChoice("interpolation-blend", blend, {"on", "off"});
    method.interpolation_blend = blend == "on";
  }
  return method;
}

void AddJointMapOption(po::options_description& options) {
  options.add_options()("joint-map", po::value<std::string>()->default_value("auto"),
                        "clips of another rig than the model's: auto (by joint names, else the "
                        "hierarchy) or a file of 'rig_joint slot' lines (docs/retargeting.md)");
}

std::string JointMapOption(const po::variables_map& vm) {
  return vm["joint-map"].as<std::string>();
}

}  // namespace silk::cli
