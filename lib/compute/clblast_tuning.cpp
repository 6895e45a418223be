#include "lib/compute/clblast_tuning.h"

#include <clblast.h>

#include <cstdlib>
#include <fstream>
#include <iostream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>

#include "lib/util/cache_folder.h"
#include "lib/util/error.h"

namespace silk {

// Generated from lib/compute/tuning/pocl-x86_64.json by lib/compute/tuning/embed_tuning.cmake.
extern const char kShippedTuningName[];
extern const char kShippedTuningText[];

namespace {

constexpr const char* kFormat = "silk-clblast-tuning";

bool StartsWith(const std::string& text, const std::string& prefix) {
  return text.compare(0, prefix.size(), prefix) == 0;
}

std::string OptionalString(const nlohmann::json& entry, const char* key, const std::string& where) {
  if (!entry.contains(key)) return "";
  if (!entry[key].is_string()) throw Error(where + ": \"" + key + "\" must be a string");
  return entry[key].get<std::string>();
}

std::string KernelList(const ClblastParameters& kernels) {
  std::string list;
  for (const auto& [kernel, parameters] : kernels) list += (list.empty() ? "" : ", ") + kernel;
  return list;
}

}  // namespace

const char* ShippedTuningText() { return kShippedTuningText; }
const char* ShippedTuningName() { return kShippedTuningName; }

bool TuningEntry::Matches(const std::string& platform_name, const std::string& device_name,
                          const std::string& device_version) const {
  return precision == 32 && platform_name.find(platform_contains) != std::string::npos &&
         StartsWith(device_name, device_prefix) && (device.empty() || device == device_name) &&
         device_version.find(device_version_contains) != std::string::npos;
}

std::vector<TuningEntry> ParseTuningFile(const std::string& text, const std::string& source_name) {
  nlohmann::json root;
  try {
    root = nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    throw Error(source_name + ": not valid JSON (" + e.what() + ")");
  }
  if (!root.is_object() || root.value("format", std::string()) != kFormat)
    throw Error(source_name + ": not a silk tuning file (expected \"format\": \"" + kFormat +
                "\")");
  if (!root.contains("version") || root["version"] != 1)
    throw Error(source_name + ": unsupported tuning file version (expected 1)");
  if (!root.contains("entries") || !root["entries"].is_array())
    throw Error(source_name + ": \"entries\" must be an array");
  std::vector<TuningEntry> entries;
  for (size_t i = 0; i < root["entries"].size(); ++i) {
    const nlohmann::json& e = root["entries"][i];
    const std::string where = source_name + ": entry " + std::to_string(i);
    if (!e.is_object()) throw Error(where + " must be an object");
    TuningEntry entry;
    entry.name = OptionalString(e, "name", where);
    entry.platform_contains = OptionalString(e, "platform_contains", where);
    entry.device_prefix = OptionalString(e, "device_prefix", where);
    entry.device = OptionalString(e, "device", where);
    entry.device_version_contains = OptionalString(e, "device_version_contains", where);
    if (e.contains("precision")) {
      if (!e["precision"].is_number_integer())
        throw Error(where + ": \"precision\" must be an integer (32)");
      entry.precision = e["precision"].get<int>();
    }
    if (!e.contains("kernels") || !e["kernels"].is_object() || e["kernels"].empty())
      throw Error(where + ": \"kernels\" must be a non-empty object");
    for (const auto& [kernel, parameters] : e["kernels"].items()) {
      if (!parameters.is_object() || parameters.empty())
        throw Error(where + ": kernel " + kernel + " must be a non-empty object of parameters");
      for (const auto& [name, value] : parameters.items()) {
        if (!value.is_number_unsigned())
          throw Error(where + ": " + kernel + "." + name + " must be a non-negative integer");
        entry.kernels[kernel][name] = value.get<size_t>();
      }
    }
    entry.gemm_backend = OptionalString(e, "gemm", where);
    if (!entry.gemm_backend.empty() && entry.gemm_backend != "cpu" &&
        entry.gemm_backend != "clblast")
      throw Error(where + ": \"gemm\" must be \"cpu\" or \"clblast\"");
    entries.push_back(std::move(entry));
  }
  return entries;
}

std::string TuningFileText(const std::vector<TuningEntry>& entries) {
  nlohmann::json list = nlohmann::json::array();
  for (const TuningEntry& e : entries) {
    nlohmann::json j;
    j["name"] = e.name;
    if (!e.platform_contains.empty()) j["platform_contains"] = e.platform_contains;
    if (!e.device_prefix.empty()) j["device_prefix"] = e.device_prefix;
    if (!e.device.empty()) j["device"] = e.device;
    if (!e.device_version_contains.empty())
      j["device_version_contains"] = e.device_version_contains;
    j["precision"] = e.precision;
    j["kernels"] = e.kernels;
    if (!e.gemm_backend.empty()) j["gemm"] = e.gemm_backend;
    list.push_back(j);
  }
  nlohmann::json root = {{"format", kFormat}, {"version", 1}, {"entries", list}};
  return root.dump(2) + "\n";
}

std::string SanitiseDeviceName(const std::string& device_name) {
  std::string name = device_name;
  for (char& c : name) {
    const bool keep = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                      c == '-' || c == '.' || c == '_';
    if (!keep) c = '_';
  }
  return name;
}

std::string TuningCachePath(const std::string& device_name) {
  const std::string explicit_path = EnvOrEmpty("SILK_TUNING_FILE");
  if (!explicit_path.empty()) return explicit_path;
  const std::string folder = SilkCacheFolder();
  if (folder.empty()) return "";
  return folder + "/clblast-" + SanitiseDeviceName(device_name) + ".json";
}

std::string ClblastTuning::Describe(const std::string& device_name) const {
  std::string line = "CLBlast tuning for " + device_name + ": " + source;
  if (!kernels.empty()) line += " [" + KernelList(kernels) + "]";
  return line;
}

ClblastTuning FindClblastTuning(const std::string& platform_name, const std::string& device_name,
                                const std::string& device_version, const std::string& cache_path) {
  ClblastTuning tuning;
  if (!cache_path.empty()) {
    std::ifstream in(cache_path, std::ios::binary);
    if (in) {
      std::stringstream text;
      text << in.rdbuf();
      try {
        for (const TuningEntry& e : ParseTuningFile(text.str(), cache_path)) {
          if (e.Matches(platform_name, device_name, device_version)) {
            tuning.source = "cache file " + cache_path + " (entry " + e.name + ")";
            tuning.kernels = e.kernels;
            tuning.gemm_backend = e.gemm_backend;
            return tuning;
          }
        }
      } catch (const Error& e) {
        tuning.warning = std::string("ignoring the tuning cache: ") + e.what();
      }
    }
  }
  for (const TuningEntry& e : ParseTuningFile(kShippedTuningText, kShippedTuningName)) {
    if (e.Matches(platform_name, device_name, device_version)) {
      tuning.source =
          std::string("shipped defaults ") + kShippedTuningName + " (entry " + e.name + ")";
      tuning.kernels = e.kernels;
      tuning.gemm_backend = e.gemm_backend;
      return tuning;
    }
  }
  tuning.source = "none (CLBlast's own database)";
  return tuning;
}

void ApplyClblastParameters(cl_device_id device, const ClblastParameters& kernels) {
  for (const auto& [kernel, parameters] : kernels) {
    const std::unordered_map<std::string, size_t> values(parameters.begin(), parameters.end());
    const clblast::StatusCode status =
        clblast::OverrideParameters(device, kernel, clblast::Precision::kSingle, values);
    if (status != clblast::StatusCode::kSuccess) {
      throw Error("CLBlast refused the tuned parameters of " + kernel + " (status " +
                  std::to_string(static_cast<int>(status)) +
                  (status == clblast::StatusCode::kMissingOverrideParameter
                       ? ": a parameter is missing)"
                   : status == clblast::StatusCode::kInvalidOverrideKernel ? ": unknown kernel)"
                                                                           : ")"));
    }
  }
}

const ClblastTuning& EnsureClblastTuning(const cl::DeviceInfo& device) {
  static std::mutex mutex;
  static std::map<cl_device_id, ClblastTuning> applied;
  std::lock_guard<std::mutex> lock(mutex);
  auto found = applied.find(device.device);
  if (found != applied.end()) return found->second;
  ClblastTuning tuning;
  if (EnvOrEmpty("SILK_TUNING") == "off") {
    tuning.source = "off (SILK_TUNING=off)";
  } else {
    tuning = FindClblastTuning(device.platform_name, device.device_name, device.version,
                               TuningCachePath(device.device_name));
    try {
      ApplyClblastParameters(device.device, tuning.kernels);
    } catch (const Error& e) {
      tuning.warning += (tuning.warning.empty() ? "" : "; ") + std::string(e.what()) + " from " +
                        tuning.source + "; CLBlast's defaults stay for it";
    }
  }
  if (!tuning.warning.empty()) std::cerr << "silk: warning: " << tuning.warning << "\n";
  return applied.emplace(device.device, std::move(tuning)).first->second;
}

}  // namespace silk
