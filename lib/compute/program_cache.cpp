#include "lib/compute/program_cache.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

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
#include <utility>
#include <vector>

#include "lib/compute/kernel_sources.h"
#include "lib/compute/layernorm.h"
#include "lib/util/atomic_file.h"
#include "lib/util/cache_folder.h"

namespace silk::cl {

namespace {

struct Cache {
  std::mutex mutex;
  std::map<std::tuple<cl_context, std::string, std::string>, Program> programs;
  std::map<std::tuple<cl_context, std::string, std::string, std::string>, Kernel> kernels;
  int built = 0;
  bool compile_announced = false;
  struct Unsaved {
    std::string device, file, text;
  };
  std::vector<Unsaved> unsaved;  // built from source, binary not yet in the cache folder
};

// Never destroyed: the OpenCL driver may already be torn down when statics are destroyed.
Cache& TheCache() {
  static Cache* cache = new Cache;
  return *cache;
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

std::string ReadIfPresent(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return "";
  std::stringstream bytes;
  bytes << in.rdbuf();
  return bytes.str();
}

// The cache file of a program: named by a hash of the device, its driver and the program text.
std::string BinaryPath(const std::string& folder, cl_device_id device, const std::string& text) {
  return folder + "/" +
         Hash(DeviceString(device, CL_DEVICE_NAME) + "\n" +
              DeviceString(device, CL_DEVICE_VERSION) + "\n" +
              DeviceString(device, CL_DRIVER_VERSION) + "\n" + text) +
         ".bin";
}

// Builds the program from source, or from the device binary an earlier process cached for the
// same device, driver, source and defines (PoCL preprocesses the whole OpenCL C header on every
// source build, ~0.1-0.3 s per program even when its own cache holds the compiled code).
Program BuildProgram(Cache& cache, const Context& context, const std::string& file,
                     const std::string& text) {
  const std::string folder = ProgramCacheFolder();
  cl_device_id device = context.device();
  const std::string path = folder.empty() ? "" : BinaryPath(folder, device, text);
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
  // Not saved here: asking PoCL for a program's binary makes it compile every kernel of the
  // program at once (a cold fill took 6 s instead of 2.5 s), so SpawnBinaryCacheWriter hands
  // the programs to a background process at exit.
  if (!path.empty()) cache.unsaved.push_back({DeviceString(device, CL_DEVICE_NAME), file, text});
  return program;
}

void SaveBinary(const Context& context, const std::string& file, const std::string& text) {
  const std::string folder = ProgramCacheFolder();
  if (folder.empty()) return;
  cl_device_id device = context.device();
  const std::string path = BinaryPath(folder, device, text);
  if (Program::FromBinary(context, ReadIfPresent(path), "")) return;  // another writer was first
  const std::string binary = Program(context, text, "", "cl_kernels/" + file).Binary();
  std::filesystem::create_directories(folder);
  if (!binary.empty()) WriteFileAtomically(path, binary);
}

// What every program starts with, after its own #defines: the host constants the kernels use
// (one definition, on the host) and cl_kernels/common.cl.
const std::string& ProgramPrelude() {
  static const std::string prelude = [] {
    char eps[64];
    std::snprintf(eps, sizeof eps, "#define LAYERNORM_EPS %.9gf\n", kLayerNormEps);
    const char* common = FindKernelSource("common.cl");
    if (!common) throw Error("no embedded OpenCL kernel file cl_kernels/common.cl");
    return std::string(eps) + "#line 1 \"common.cl\"\n" + common + "\n";
  }();
  return prelude;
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
  Program program =
      BuildProgram(cache, context, file,
                   defines + "\n" + ProgramPrelude() + "#line 1 \"" + file + "\"\n" + source);
  cache.programs.emplace(key, program);
  ++cache.built;
  return program;
}

}  // namespace

std::string ProgramCacheFolder() {
  const std::string explicit_folder = EnvOrEmpty("SILK_KERNEL_CACHE");
  if (explicit_folder == "off") return "";
  if (!explicit_folder.empty()) return explicit_folder;
  const std::string folder = SilkCacheFolder();
  return folder.empty() ? "" : folder + "/kernels";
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

void SpawnBinaryCacheWriter(const std::string& executable) {
  Cache& cache = TheCache();
  std::vector<Cache::Unsaved> unsaved;
  {
    std::lock_guard<std::mutex> lock(cache.mutex);
    unsaved.swap(cache.unsaved);
  }
  if (unsaved.empty() || executable.empty()) return;
  // silk save-kernels DEVICE FILE HEX(TEXT) [FILE HEX(TEXT)]...: the texts as hex, so that any
  // byte survives the argument vector.
  std::vector<std::string> args = {executable, "save-kernels", unsaved.front().device};
  for (const Cache::Unsaved& u : unsaved) {
    if (u.device != args[2]) continue;  // one device per process in practice
    static const char kHex[] = "0123456789abcdef";
    std::string hex;
    for (unsigned char c : u.text) hex += kHex[c >> 4], hex += kHex[c & 15];
    args.push_back(u.file);
    args.push_back(hex);
  }
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  // Detached (setsid: no controlling terminal), at idle priority, with stdin/stdout/stderr on
  // /dev/null so that a pipe the parent writes to is closed when the parent exits.
  posix_spawn_file_actions_t actions;
  posix_spawnattr_t attributes;
  posix_spawn_file_actions_init(&actions);
  for (int fd = 0; fd <= 2; ++fd)
    posix_spawn_file_actions_addopen(&actions, fd, "/dev/null", fd == 0 ? O_RDONLY : O_WRONLY, 0);
  posix_spawnattr_init(&attributes);
  posix_spawnattr_setflags(&attributes, POSIX_SPAWN_SETSID);
  pid_t pid = 0;
  const int spawned =
      posix_spawn(&pid, executable.c_str(), &actions, &attributes, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  posix_spawnattr_destroy(&attributes);
  // SILK_KERNEL_CACHE_WAIT=1: wait for the writer (scripts/setup's warm-up, tests).
  if (spawned == 0 && EnvOrEmpty("SILK_KERNEL_CACHE_WAIT") == "1") waitpid(pid, nullptr, 0);
}

void SaveProgramBinaries(const Context& context,
                         const std::vector<std::pair<std::string, std::string>>& programs) {
  const std::string folder = ProgramCacheFolder();
  if (folder.empty()) return;
  std::filesystem::create_directories(folder);
  // Writers take turns (several commands may end at once); a later one finds the binaries
  // written and skips them.
  const int lock = open((folder + "/.lock").c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (lock >= 0) flock(lock, LOCK_EX);
  for (const auto& [file, text] : programs) SaveBinary(context, file, text);
  if (lock >= 0) close(lock);
}

int BuiltProgramCount() {
  Cache& cache = TheCache();
  std::lock_guard<std::mutex> lock(cache.mutex);
  return cache.built;
}

}  // namespace silk::cl
