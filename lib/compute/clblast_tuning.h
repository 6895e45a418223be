#pragma once

// CLBlast kernel parameters for devices its database does not know (PoCL's CPU device), applied
// with clblast::OverrideParameters before the first GEMM on a device (see docs/performance.md,
// "Tuning"). Looked up in this order:
//   1. the per-device cache file written by `silk tune` (TuningCachePath; SILK_TUNING_FILE
//      overrides the path),
//   2. the defaults shipped in lib/compute/tuning/*.json (embedded at build time), matched by
//   platform
//      name, device name prefix and device version,
//   3. nothing: CLBlast's own database.
// SILK_TUNING=off skips all of it. A cache file that cannot be read or parsed is not fatal: the
// lookup warns (ClblastTuning::warning, printed once on stderr) and goes on with 2.
//
// Tuning file format (JSON, the same for the shipped defaults and the cache):
//   {"format": "silk-clblast-tuning", "version": 1, "entries": [{
//      "name": "...", "platform_contains": "...", "device_prefix": "...", "device": "...",
//      "device_version_contains": "...", "precision": 32,
//      "kernels": {"Xgemm": {"MWG": 64, ...}, "XgemmDirect": {...}, "GemmRoutine": {...}},
//      "gemm": "cpu"}]}
// "gemm" (optional) is the GEMM backend `--gemm auto` picks for the device ("cpu" or
// "clblast", lib/compute/gemm.h), as `silk tune` measured it.
// An entry matches a device when every match field it has holds ("device" is the exact device
// name); the first matching entry with precision 32 wins. Each kernel must name all of its
// parameters (CLBlast refuses a partial set).

#include <cstddef>
#include <map>
#include <string>
#include <vector>

#include "lib/compute/device.h"

namespace silk {

// Kernel name -> parameter name -> value, as clblast::OverrideParameters takes them.
using ClblastParameters = std::map<std::string, std::map<std::string, size_t>>;

struct TuningEntry {
  std::string name;
  // Match fields; an empty one matches anything.
  std::string platform_contains, device_prefix, device, device_version_contains;
  int precision = 32;
  ClblastParameters kernels;
  std::string gemm_backend;  // "", "cpu" or "clblast"
  bool Matches(const std::string& platform_name, const std::string& device_name,
               const std::string& device_version) const;
};

// Parses a tuning file. Throws silk::Error("<source_name>: ...") naming what is wrong.
std::vector<TuningEntry> ParseTuningFile(const std::string& text, const std::string& source_name);

// One tuning file (the entries above) as JSON text, for `silk tune`.
std::string TuningFileText(const std::vector<TuningEntry>& entries);

// The shipped defaults (lib/compute/tuning/pocl-x86_64.json, embedded) and their name.
const char* ShippedTuningText();
const char* ShippedTuningName();

// "pthread-skylake-avx512-AMD EPYC" -> "pthread-skylake-avx512-AMD_EPYC": letters, digits, '-',
// '.', '_' kept, everything else '_'.
std::string SanitiseDeviceName(const std::string& device_name);

// SILK_TUNING_FILE if set, else $XDG_CACHE_HOME/silk/clblast-<sanitised>.json, else
// $HOME/.cache/silk/clblast-<sanitised>.json. Empty when none of these variables is set.
std::string TuningCachePath(const std::string& device_name);

struct ClblastTuning {
  // Where the parameters came from: "cache file PATH (entry NAME)", "shipped defaults FILE
  // (entry NAME)", "none (CLBlast's own database)" or "off (SILK_TUNING=off)".
  std::string source;
  std::string warning;  // non-empty when a cache file was ignored, and why
  ClblastParameters kernels;
  std::string gemm_backend;  // the matched entry's "gemm", if any
  // One line for stderr: "CLBlast tuning for DEVICE: SOURCE [Xgemm, GemmRoutine]".
  std::string Describe(const std::string& device_name) const;
};

// The lookup described at the top, without applying anything. `cache_path` empty = no cache.
ClblastTuning FindClblastTuning(const std::string& platform_name, const std::string& device_name,
                                const std::string& device_version, const std::string& cache_path);

// Passes every kernel's parameters to clblast::OverrideParameters for single precision. Throws
// silk::Error naming the kernel when CLBlast refuses them (e.g. a parameter is missing).
void ApplyClblastParameters(cl_device_id device, const ClblastParameters& kernels);

// Once per device per process (thread-safe): FindClblastTuning (honouring SILK_TUNING=off and
// the cache path of TuningCachePath) and ApplyClblastParameters; prints the warning, if any, on
// stderr. Later calls return the same result without applying again. Gemm/GemmBatched call it.
// Parameters that CLBlast refuses are reported as a warning and CLBlast's defaults stay.
const ClblastTuning& EnsureClblastTuning(const cl::DeviceInfo& device);

}  // namespace silk
