#include "lib/program_cache.h"

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <sstream>
#include <tuple>

#include "dataio/atomic_file.h"
#include "lib/kernel_sources.h"

namespace silk::cl {

namespace {

struct Cache {
  std::mutex mutex;
  std::map<std::tuple<cl_context, std::string, std::string>, Program> programs;
  std::map<std::tuple<cl_context, std::string, std::string, std::string>, Kernel> kernels;
  int built = 0;
  bool compile_announced = false;
};

// Never destroyed: the OpenCL driver may already be torn down when statics are destroyed.
Cache& TheCache() {
  static Cache* cache = new Cache;
  return *cache;
}

std::string DeviceString(cl_device_id device, cl_device_info what) {
  size_t size = 0;
  if (clGetDeviceInfo(device, what, 0, nullptr, &size) != CL_SUCCESS || size == 0) return "";
  std::string text(size, '\0');
  clGetDeviceInfo(device, what, size, text.data(), nullptr);
  while (!text.empty() && text.back() == '\0') text.pop_back();
  return text;
}

// 128-bit FNV-1a (two 64-bit lanes with different offsets) as 32 hex digits.
std::string Hash(const std::string& text) {
  uint64_t h1 = 14695981039346656037ull, h2 = 0x9ae16a3b2f90404full;
  for (unsigned char c : text) {
    h1 = (h1 ^ c) * 1099511628211ull;
    h2 = (h2 ^ c) * 0x100000001b3ull + 0x9e3779b97f4a7c15ull;
  }
  char out[33];
  std::snprintf(out, sizeof out, "%016llx%016llx", static_cast<unsigned long long>(h1),
                static_cast<unsigned long long>(h2));
  return out;
}

std::string EnvOrEmpty(const char* name) {
  const char* value = std::getenv(name);
  return value ? value : "";
}

std::string ReadIfPresent(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return "";
  std::stringstream bytes;
  bytes << in.rdbuf();
  return bytes.str();
}

// Builds the program from source, or from the device binary an earlier process cached for the
// same device, driver, source and defines (PoCL preprocesses the whole OpenCL C header on every
// source build, ~0.1-0.3 s per program even when its own cache holds the compiled code).
Program BuildProgram(Cache& cache, const Context& context, const std::string& file,
                     const std::string& text) {
  const std::string folder = ProgramCacheFolder();
  cl_device_id device = context.device();
  const std::string key = Hash(DeviceString(device, CL_DEVICE_NAME) + "\n" +
                               DeviceString(device, CL_DEVICE_VERSION) + "\n" +
                               DeviceString(device, CL_DRIVER_VERSION) + "\n" + text);
  const std::string path = folder.empty() ? "" : folder + "/" + key + ".bin";
  if (!path.empty()) {
    Program cached = Program::FromBinary(context, ReadIfPresent(path), "");
    if (cached) return cached;
  }
  if (!cache.compile_announced) {
    cache.compile_announced = true;
    std::cerr << "silk: compiling OpenCL kernels for " << DeviceString(device, CL_DEVICE_NAME)
              << " (first use; "
              << (path.empty() ? std::string("no cache folder, set SILK_KERNEL_CACHE")
                               : "kept in " + folder + " for later runs")
              << ")\n";
  }
  Program program(context, text, "", "cl_kernels/" + file);
  if (!path.empty()) {
    const std::string binary = program.Binary();
    try {
      std::filesystem::create_directories(folder);
      if (!binary.empty()) WriteFileAtomically(path, binary);
    } catch (const std::exception&) {
      // The cache only saves time: a folder we cannot write leaves every build from source.
    }
  }
  return program;
}

Program GetProgramLocked(Cache& cache, const Context& context, const std::string& file,
                         const std::string& defines) {
  const auto key = std::make_tuple(context.get(), file, defines);
  auto it = cache.programs.find(key);
  if (it != cache.programs.end()) return it->second;
  const char* source = FindKernelSource(file.c_str());
  if (!source) throw Error("no embedded OpenCL kernel file cl_kernels/" + file);
  // -cl-fp32-correctly-rounded-divide-sqrt etc. are left out: defaults are IEEE on PoCL and
  // the tests measure the error. No fast-math: results must match the CPU reference.
  Program program = BuildProgram(cache, context, file, defines + "\n#line 1\n" + source);
  cache.programs.emplace(key, program);
  ++cache.built;
  return program;
}

}  // namespace

std::string ProgramCacheFolder() {
  const std::string explicit_folder = EnvOrEmpty("SILK_KERNEL_CACHE");
  if (explicit_folder == "off") return "";
  if (!explicit_folder.empty()) return explicit_folder;
  std::string base = EnvOrEmpty("XDG_CACHE_HOME");
  if (base.empty()) {
    const std::string home = EnvOrEmpty("HOME");
    if (home.empty()) return "";
    base = home + "/.cache";
  }
  return base + "/silk/kernels";
}

Program GetProgram(const Context& context, const std::string& file, const std::string& defines) {
  Cache& cache = TheCache();
  std::lock_guard<std::mutex> lock(cache.mutex);
  return GetProgramLocked(cache, context, file, defines);
}

Kernel GetKernel(const Context& context, const std::string& file, const std::string& kernel_name,
                 const std::string& defines) {
  Cache& cache = TheCache();
  std::lock_guard<std::mutex> lock(cache.mutex);
  const auto key = std::make_tuple(context.get(), file, defines, kernel_name);
  auto it = cache.kernels.find(key);
  if (it != cache.kernels.end()) return it->second;
  Program program = GetProgramLocked(cache, context, file, defines);
  Kernel kernel(program, kernel_name.c_str());
  cache.kernels.emplace(key, kernel);
  return kernel;
}

int BuiltProgramCount() {
  Cache& cache = TheCache();
  std::lock_guard<std::mutex> lock(cache.mutex);
  return cache.built;
}

}  // namespace silk::cl
