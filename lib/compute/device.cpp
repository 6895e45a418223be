#include "lib/compute/device.h"

#include <algorithm>
#include <cctype>
#include <cstdlib>

#include "lib/compute/program_cache.h"
#include "lib/util/text.h"

#if defined(__SSE2__)
#include <pmmintrin.h>
#include <xmmintrin.h>
#endif

namespace silk::cl {

namespace {

std::string TypeName(cl_device_type type) {
  if (type & CL_DEVICE_TYPE_GPU) return "GPU";
  if (type & CL_DEVICE_TYPE_CPU) return "CPU";
  if (type & CL_DEVICE_TYPE_ACCELERATOR) return "accelerator";
  return "other";
}

size_t RoundUp(size_t n, size_t multiple) { return (n + multiple - 1) / multiple * multiple; }

}  // namespace

void FlushDenormalsToZero() {
#if defined(__SSE2__)
  _MM_SET_FLUSH_ZERO_MODE(_MM_FLUSH_ZERO_ON);
  _MM_SET_DENORMALS_ZERO_MODE(_MM_DENORMALS_ZERO_ON);
#endif
}

std::vector<DeviceInfo> ListDevices() {
  // Before the first OpenCL call: a CPU driver's worker threads inherit this thread's
  // floating-point mode (see device.h).
  FlushDenormalsToZero();
  cl_uint platform_count = 0;
  const cl_int err = clGetPlatformIDs(0, nullptr, &platform_count);
  if (err == -1001 /* CL_PLATFORM_NOT_FOUND_KHR */ || platform_count == 0) {
    throw Error(
        "no OpenCL platform found: install an OpenCL driver (e.g. Debian's pocl-opencl-icd) "
        "and check /etc/OpenCL/vendors");
  }
  Check(err, "clGetPlatformIDs");
  std::vector<cl_platform_id> platforms(platform_count);
  SILK_CL_CHECK(clGetPlatformIDs(platform_count, platforms.data(), nullptr));
  std::vector<DeviceInfo> devices;
  for (cl_platform_id platform : platforms) {
    cl_uint device_count = 0;
    const cl_int derr = clGetDeviceIDs(platform, CL_DEVICE_TYPE_ALL, 0, nullptr, &device_count);
    if (derr == CL_DEVICE_NOT_FOUND || device_count == 0) continue;
    Check(derr, "clGetDeviceIDs");
    std::vector<cl_device_id> ids(device_count);
    SILK_CL_CHECK(clGetDeviceIDs(platform, CL_DEVICE_TYPE_ALL, device_count, ids.data(), nullptr));
    const std::string platform_name = PlatformString(platform, CL_PLATFORM_NAME);
    for (cl_device_id id : ids) {
      DeviceInfo info;
      info.platform = platform;
      info.device = id;
      info.platform_name = platform_name;
      info.device_name = DeviceString(id, CL_DEVICE_NAME);
      info.type = TypeName(DeviceValue<cl_device_type>(id, CL_DEVICE_TYPE));
      info.version = DeviceString(id, CL_DEVICE_VERSION);
      info.global_memory_bytes = DeviceValue<cl_ulong>(id, CL_DEVICE_GLOBAL_MEM_SIZE);
      info.compute_units = DeviceValue<cl_uint>(id, CL_DEVICE_MAX_COMPUTE_UNITS);
      info.max_work_group_size = DeviceValue<size_t>(id, CL_DEVICE_MAX_WORK_GROUP_SIZE);
      info.base_address_align_bytes = DeviceValue<cl_uint>(id, CL_DEVICE_MEM_BASE_ADDR_ALIGN) / 8;
      devices.push_back(info);
    }
  }
  if (devices.empty()) throw Error("no OpenCL device found on any OpenCL platform");
  return devices;
}

namespace {

// The devices a selector (or, empty, SILK_DEVICE) matches, in platform order: every one whose
// platform or device name contains it; no selector: the GPUs, else the first CPU, else the first
// device. No match throws silk::Error listing the devices.
std::vector<DeviceInfo> MatchingDevices(const std::string& selector) {
  std::string wanted = selector;
  if (wanted.empty()) {
    const char* env = std::getenv("SILK_DEVICE");
    if (env) wanted = env;
  }
  const std::vector<DeviceInfo> devices = ListDevices();
  std::vector<DeviceInfo> matches;
  if (wanted.empty()) {
    for (const DeviceInfo& d : devices)
      if (d.type == "GPU") matches.push_back(d);
    for (const DeviceInfo& d : devices)
      if (matches.empty() && d.type == "CPU") matches.push_back(d);
    if (matches.empty()) matches.push_back(devices.front());
    return matches;
  }
  const std::string needle = Lower(wanted);
  for (const DeviceInfo& d : devices) {
    if (Lower(d.platform_name).find(needle) != std::string::npos ||
        Lower(d.device_name).find(needle) != std::string::npos) {
      matches.push_back(d);
    }
  }
  if (!matches.empty()) return matches;
  std::string names;
  for (const DeviceInfo& d : devices) {
    names += (names.empty() ? "" : "; ") + d.platform_name + " / " + d.device_name;
  }
  throw Error("no OpenCL device matches '" + wanted + "' (devices: " + names + ")");
}

}  // namespace

DeviceInfo SelectDevice(const std::string& selector) { return MatchingDevices(selector).front(); }

DeviceInfo SelectDeviceForRank(const std::string& selector, int local_rank) {
  std::vector<std::string> entries;
  for (size_t begin = 0; begin <= selector.size();) {
    size_t end = selector.find(',', begin);
    if (end == std::string::npos) end = selector.size();
    if (end > begin) entries.push_back(selector.substr(begin, end - begin));
    begin = end + 1;
  }
  if (entries.size() > 1) return SelectDevice(entries[local_rank % entries.size()]);
  const std::vector<DeviceInfo> matches = MatchingDevices(selector);
  return matches[local_rank % matches.size()];
}

Runtime::Runtime(const std::string& selector, bool profiling)
    : Runtime(SelectDevice(selector), profiling) {}

Runtime::Runtime(const DeviceInfo& device, bool profiling)
    : device_(device),
      context_(device.device),
      queue_(context_, profiling),
      gemm_backend_(ResolveGemmBackend(device)) {}

Buffer Runtime::Scratch(size_t bytes) const {
  if (!scratch_ || scratch_.bytes() < bytes) scratch_ = Buffer(context_, bytes);
  return scratch_;
}

Kernel Runtime::GetKernel(const std::string& file, const std::string& kernel_name,
                          const std::string& defines) const {
  return cl::GetKernel(context_, file, kernel_name, defines);
}

void Runtime::Launch1D(const Kernel& kernel, size_t n) const {
  if (n == 0) return;
  const size_t local = std::min<size_t>(kernel.MaxWorkGroupSize(device_.device), 256);
  queue_.Enqueue(kernel, {RoundUp(n, local)}, {local});
}

void Runtime::Launch2D(const Kernel& kernel, size_t n0, size_t n1) const {
  if (n0 == 0 || n1 == 0) return;
  const size_t max_local = std::min<size_t>(kernel.MaxWorkGroupSize(device_.device), 256);
  size_t local0 = 1;
  while (local0 * 2 <= std::min<size_t>(max_local, 64) && local0 < n0) local0 *= 2;
  size_t local1 = 1;
  while (local0 * local1 * 2 <= max_local && local1 < n1) local1 *= 2;
  queue_.Enqueue(kernel, {RoundUp(n0, local0), RoundUp(n1, local1)}, {local0, local1});
}

void Runtime::LaunchGroups(const Kernel& kernel, size_t groups, size_t local) const {
  if (groups == 0) return;
  queue_.Enqueue(kernel, {groups * local}, {local});
}

size_t Runtime::ReductionLocalSize(const Kernel& kernel, size_t limit) const {
  const size_t max_local =
      std::min({kernel.MaxWorkGroupSize(device_.device), device_.max_work_group_size, limit});
  size_t local = 1;
  while (local * 2 <= max_local) local *= 2;
  return local;
}

}  // namespace silk::cl
