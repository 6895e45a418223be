#pragma once

// The options several commands share, each defined once with one help text: a command adds a
// group to its options_description before ParseOrHelp (cli/command.h) and reads it back from
// the variables_map after. (--gemm, which ParseOrHelp applies itself, is AddGemmOption in
// cli/command.h.)

#include <boost/program_options.hpp>
#include <optional>
#include <string>

#include "lib/fill/fill_clip.h"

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

// How a model fills, as silk fill, silk eval and silk blend take it: --end-correction on|off
// (default on), --mirror-average auto|on|off (auto) and, `with_blend`, --interpolation-blend
// on|off (on; silk blend fits the blend and has no such option).
void AddFillMethodOptions(boost::program_options::options_description& options,
                          bool with_blend = true);
// The options given, into a FillMethod (lib/fill/fill_clip.h; its model left unset). Throws the
// one-line silk::Error of CheckChoice / ParseMirrorMode for another word.
FillMethod FillMethodOptions(const boost::program_options::variables_map& vm);

// --joint-map auto|FILE (default auto): how a clip of another rig than the model's maps onto it
// (docs/retargeting.md); for silk fill and silk eval.
void AddJointMapOption(boost::program_options::options_description& options);
std::string JointMapOption(const boost::program_options::variables_map& vm);

}  // namespace silk::cli
