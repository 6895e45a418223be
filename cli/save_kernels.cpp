// silk save-kernels: writes the compiled OpenCL programs of an earlier silk process into the
// kernel cache (lib/compute/program_cache.h). silk starts it itself, detached, when a command built
// programs from source; not meant to be run by hand.

#include <unistd.h>

#include <cstdlib>
#include <iostream>
#include <string>
#include <utility>
#include <vector>

#include "cli/command.h"
#include "lib/compute/device.h"
#include "lib/compute/program_cache.h"
#include "lib/util/error.h"

namespace silk::cli {

namespace {

std::string FromHex(const std::string& hex) {
  auto digit = [](char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    throw Error("save-kernels: a program text is not hex");
  };
  if (hex.size() % 2) throw Error("save-kernels: a program text is not hex");
  std::string text;
  for (size_t i = 0; i < hex.size(); i += 2)
    text += static_cast<char>(digit(hex[i]) * 16 + digit(hex[i + 1]));
  return text;
}

int Run(const Args& args) {
  if (args.empty() || args[0] == "--help" || args[0] == "-h" || args.size() % 2 == 0) {
    std::cout << "usage: silk save-kernels DEVICE FILE HEX [FILE HEX]...\n\n"
                 "Builds each OpenCL program (its text in hex) on DEVICE and writes its binary "
                 "into the kernel cache (SILK_KERNEL_CACHE, ~/.cache/silk/kernels). silk starts "
                 "it in the background after a command that compiled kernels.\n";
    return args.empty() || args.size() % 2 == 0 ? 2 : 0;
  }
  // Idle priority when nobody waits for it (a failure to lower it changes nothing else).
  const char* wait = std::getenv("SILK_KERNEL_CACHE_WAIT");
  if (!(wait && std::string(wait) == "1") && nice(19) == -1) {
    // Still correct at normal priority.
  }
  std::vector<std::pair<std::string, std::string>> programs;
  for (size_t i = 1; i + 1 < args.size(); i += 2)
    programs.emplace_back(args[i], FromHex(args[i + 1]));
  const cl::DeviceInfo device = cl::SelectDevice(args[0]);
  const cl::Context context(device.device);
  cl::SaveProgramBinaries(context, programs);
  return 0;
}

const Registration kRegistration{
    "save-kernels", "(internal) cache compiled OpenCL kernels; silk starts it itself", &Run};

}  // namespace

}  // namespace silk::cli
