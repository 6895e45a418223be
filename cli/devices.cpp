// silk devices [--json]: the OpenCL devices silk can run on, and which one it would choose.

#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>

#include "cli/command.h"
#include "cli/options.h"
#include "lib/compute/device.h"

namespace silk::cli {

namespace {

int Run(const Args& args) {
  namespace po = boost::program_options;
  po::options_description options("options");
  options.add_options()("json", "print a JSON array instead of a table");
  AddDeviceOption(options);
  po::positional_options_description positional;
  po::variables_map vm;
  if (!ParseOrHelp(args, "devices", "[--json] [--device NAME]",
                   "Lists the OpenCL devices with their memory and compute units; '*' marks the "
                   "one silk would use (with --device: the one that selector picks).",
                   options, positional, vm)) {
    return 0;
  }
  const std::vector<cl::DeviceInfo> devices = cl::ListDevices();
  // A selector that matches nothing still lists the devices (that is when the list helps).
  cl::DeviceInfo chosen;
  try {
    chosen = cl::SelectDevice(DeviceOption(vm));
  } catch (const Error& e) {
    std::cerr << "silk devices: warning: " << e.what() << "\n";
  }
  if (vm.count("json")) {
    nlohmann::json list = nlohmann::json::array();
    for (size_t i = 0; i < devices.size(); ++i) {
      const cl::DeviceInfo& d = devices[i];
      list.push_back({{"index", i},
                      {"platform", d.platform_name},
                      {"device", d.device_name},
                      {"type", d.type},
                      {"version", d.version},
                      {"global_memory_bytes", d.global_memory_bytes},
                      {"compute_units", d.compute_units},
                      {"max_work_group_size", d.max_work_group_size},
                      {"selected", d.device == chosen.device}});
    }
    std::cout << list.dump(2) << "\n";
    return 0;
  }
  std::printf("  %-3s %-6s %10s %5s  %s\n", "#", "type", "memory", "CUs", "platform / device");
  for (size_t i = 0; i < devices.size(); ++i) {
    const cl::DeviceInfo& d = devices[i];
    std::printf("%c %-3zu %-6s %6.1f GiB %5u  %s / %s\n", d.device == chosen.device ? '*' : ' ', i,
                d.type.c_str(), static_cast<double>(d.global_memory_bytes) / (1 << 30),
                d.compute_units, d.platform_name.c_str(), d.device_name.c_str());
  }
  return 0;
}

const Registration kRegistration{"devices", "list the OpenCL devices and the one silk uses", &Run};

}  // namespace

}  // namespace silk::cli
