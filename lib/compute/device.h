#pragma once

// Device choice and the per-process compute runtime (context + in-order queue on one device).

#include <cstddef>
#include <map>
#include <string>
#include <vector>

#include "lib/compute/cl_runtime.h"

namespace silk::cl {

struct DeviceInfo {
  cl_platform_id platform = nullptr;
  cl_device_id device = nullptr;
  std::string platform_name;
  std::string device_name;
  std::string type;     // "GPU", "CPU", "accelerator", "other"
  std::string version;  // CL_DEVICE_VERSION
  cl_ulong global_memory_bytes = 0;
  cl_uint compute_units = 0;
  size_t max_work_group_size = 0;
  size_t base_address_align_bytes = 0;  // CL_DEVICE_MEM_BASE_ADDR_ALIGN, for sub-buffers
};

// Sets flush-to-zero and denormals-are-zero for float arithmetic on this thread (x86 SSE; a
// no-op elsewhere). ListDevices calls it before the first OpenCL call, so that a CPU OpenCL
// driver's worker threads (PoCL's pthread device), which inherit the creating thread's
// floating-point mode, never compute on denormals: sharp softmax rows underflow into the
// denormal range during training, and x86 handles those ~100x slower (a 3-4x slower train
// step was measured). GPUs flush denormals in single precision by default anyway.
void FlushDenormalsToZero();

// Every device of every platform, in platform order. Throws silk::Error("no OpenCL platform
// found ...") when the ICD loader finds none.
std::vector<DeviceInfo> ListDevices();

// The device matching `selector`, a case-insensitive substring of "platform name" or "device
// name". An empty selector uses env SILK_DEVICE; if that is empty too: the first GPU, else the
// first CPU, else the first device. No match throws silk::Error listing the devices.
DeviceInfo SelectDevice(const std::string& selector = "");
// The device local rank `local_rank` of a multi-process `silk train` drives (rank 0 gets what
// SelectDevice gives). A selector listing devices separated by commas: rank i takes entry
// i mod count. One selector (or SILK_DEVICE) matching several devices: rank i takes match
// i mod matches. No selector: rank i takes GPU i mod GPUs, else the first CPU device (shared).
DeviceInfo SelectDeviceForRank(const std::string& selector, int local_rank);

// Which code computes the GEMMs (lib/compute/gemm.h): CLBlast's kernels (written for GPUs), or
// silk's own kernels for CPU devices (cl_kernels/gemm_cpu.cl).
enum class GemmBackend { kClblast, kCpu };

// The backend for `device` from `choice`: "clblast", "cpu", or "auto" (also ""): the choice
// `silk tune` recorded for this device in its tuning cache file, else "cpu" on CPU devices and
// "clblast" on the others. An empty choice reads env SILK_GEMM first. Anything else throws
// silk::Error. (Defined in lib/compute/gemm.cpp.)
GemmBackend ResolveGemmBackend(const DeviceInfo& device, const std::string& choice = "");
const char* GemmBackendName(GemmBackend backend);  // "clblast", "cpu"
// Whether `choice` is one ResolveGemmBackend takes: "auto", "clblast" or "cpu".
bool IsGemmBackendChoice(const std::string& choice);

// One context and one in-order queue on the chosen device. Layers take a Runtime&.
class Runtime {
 public:
  explicit Runtime(const std::string& selector = "", bool profiling = false);
  explicit Runtime(const DeviceInfo& device, bool profiling = false);

  const DeviceInfo& device() const { return device_; }
  const Context& context() const { return context_; }
  const Queue& queue() const { return queue_; }
  cl_device_id device_id() const { return device_.device; }

  // The GEMM backend every Gemm on this runtime uses: ResolveGemmBackend(device) at construction
  // (SILK_GEMM, the tuning cache, the device type); tests and benchmarks may switch it.
  GemmBackend gemm_backend() const { return gemm_backend_; }
  void set_gemm_backend(GemmBackend backend) { gemm_backend_ = backend; }

  // Inference promise: while frozen, no parameter (weight) tensor changes, so GemmWeights
  // (lib/compute/gemm.h) may keep each weight in the GEMM kernel's packed layout and reuse it. Set
  // by silk fill / eval after loading the model; unfreezing drops the packed copies.
  void set_weights_frozen(bool frozen) {
    weights_frozen_ = frozen;
    if (!frozen) packed_weights_.clear();
  }
  bool weights_frozen() const { return weights_frozen_; }
  // The packed copies, keyed by the GEMM layer (lib/compute/gemm_cpu.cpp).
  std::map<std::string, Buffer>& packed_weights() const { return packed_weights_; }

  // A cached kernel from cl_kernels/<file> (see program_cache.h).
  Kernel GetKernel(const std::string& file, const std::string& kernel_name,
                   const std::string& defines = "") const;

  // Enqueue helpers. Kernels guard their index (`if (i >= n) return;`), so global sizes are
  // rounded up to a multiple of a local size valid for this kernel on this device.
  // One work-item per element of an n-element range.
  void Launch1D(const Kernel& kernel, size_t n) const;
  // A 2-D range n0 x n1 (dimension 0 fastest, e.g. columns).
  void Launch2D(const Kernel& kernel, size_t n0, size_t n1) const;
  // `groups` work-groups of `local` items each (e.g. one group per row for a reduction).
  void LaunchGroups(const Kernel& kernel, size_t groups, size_t local) const;
  // A local size for a one-group-per-row reduction: a power of two <= min(preferred, the
  // kernel's CL_KERNEL_WORK_GROUP_SIZE), at most `limit`.
  size_t ReductionLocalSize(const Kernel& kernel, size_t limit = 256) const;

  void Finish() const { queue_.Finish(); }

  // A device buffer of at least `bytes` for the temporaries of ONE operation: the partial sums of
  // a reduction (column sums, gain/bias gradients), CLBlast's GEMM temporaries. One buffer for
  // all callers: the queue is in order, so a kernel that writes it runs after every earlier
  // kernel that read it. It grows on demand (the first training step), so later steps allocate
  // nothing; a buffer replaced while still in use is kept alive by OpenCL until its kernels
  // finish (hence returned by value).
  Buffer Scratch(size_t bytes) const;

 private:
  DeviceInfo device_;
  Context context_;
  Queue queue_;
  mutable Buffer scratch_;
  GemmBackend gemm_backend_;
  bool weights_frozen_ = false;
  mutable std::map<std::string, Buffer> packed_weights_;
};

}  // namespace silk::cl
