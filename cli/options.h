#pragma once

// The options several commands share, each defined once with one help text: a command adds a
// group to its options_description before ParseOrHelp (cli/command.h) and reads it back from
// the variables_map after. (--gemm, which ParseOrHelp applies itself, is AddGemmOption in
// cli/command.h.)

#include <boost/program_options.hpp>
#include <optional>
#include <string>

namespace silk::cli {

// --device NAME: the OpenCL device to run on (cl::SelectDevice, lib/compute/device.h).
void AddDeviceOption(boost::program_options::options_description& options);
// The selector given, "" when none (SelectDevice then takes $SILK_DEVICE, else the first GPU,
// else the first CPU).
std::string DeviceOption(const boost::program_options::variables_map& vm);

// --preset tiny|small|paper (default small): the model sizes (ModelConfig::Preset).
void AddPresetOption(boost::program_options::options_description& options);
// The preset given (or small); throws silk::Error "--preset: unknown preset 'X' (expected tiny,
// small or paper)" for another word.
std::string PresetOption(const boost::program_options::variables_map& vm);

// -o/--output FILE, with `help` saying what the file is and what is written without it, and
// --out, the same option under a second name (scripts use both).
void AddOutputOption(boost::program_options::options_description& options, const std::string& help);
// The file given with -o/--output or --out; nullopt when neither is. Throws silk::Error
// "-o/--output and --out exclude each other" when both are.
std::optional<std::string> GivenOutput(const boost::program_options::variables_map& vm);
// GivenOutput(vm), else `fallback`.
std::string OutputOption(const boost::program_options::variables_map& vm,
                         const std::string& fallback);

}  // namespace silk::cli
