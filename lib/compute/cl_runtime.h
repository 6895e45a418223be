#pragma once

// Thin RAII over the OpenCL 1.2 C API. Every wrapper holds one reference to its handle
// (copies retain, destructors release and never throw). Failing calls throw silk::Error with
// the call and the OpenCL error name, e.g. "clBuildProgram failed: CL_BUILD_PROGRAM_FAILURE".

#include <CL/cl.h>

#include <cstddef>
#include <cstdint>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "lib/util/error.h"

namespace silk::cl {

// "CL_OUT_OF_RESOURCES" for -5, "CL_ERROR(-1234)" for unknown codes.
const char* ErrorName(cl_int code);

// Throws silk::Error("<call> failed: <error name>") unless code is CL_SUCCESS.
void Check(cl_int code, const char* call);

// Checks an OpenCL call returning cl_int and records the call's text in the message:
//   SILK_CL_CHECK(clFinish(queue));  // "clFinish(queue) failed: CL_INVALID_COMMAND_QUEUE"
#define SILK_CL_CHECK(call) ::silk::cl::Check((call), #call)

namespace internal {
// A reference-counted OpenCL handle: Retain on copy, Release on destruction.
template <typename H, cl_int (*Retain)(H), cl_int (*Release)(H)>
class Handle {
 public:
  Handle() = default;
  // Takes ownership of one reference (does not retain).
  explicit Handle(H handle) : handle_(handle) {}
  Handle(const Handle& other) : handle_(other.handle_) {
    if (handle_) Retain(handle_);
  }
  Handle(Handle&& other) noexcept : handle_(std::exchange(other.handle_, nullptr)) {}
  Handle& operator=(Handle other) noexcept {
    std::swap(handle_, other.handle_);
    return *this;
  }
  ~Handle() {
    if (handle_) Release(handle_);
  }
  H get() const { return handle_; }
  explicit operator bool() const { return handle_ != nullptr; }

 private:
  H handle_ = nullptr;
};
}  // namespace internal

class Context {
 public:
  Context() = default;
  explicit Context(cl_device_id device);  // a context on one device
  cl_context get() const { return handle_.get(); }
  cl_device_id device() const { return device_; }

 private:
  internal::Handle<cl_context, clRetainContext, clReleaseContext> handle_;
  cl_device_id device_ = nullptr;
};

class Buffer {
 public:
  Buffer() = default;
  // An uninitialised device buffer of `bytes` bytes (> 0).
  Buffer(const Context& context, size_t bytes, cl_mem_flags flags = CL_MEM_READ_WRITE);
  cl_mem get() const { return handle_.get(); }
  size_t bytes() const { return bytes_; }
  // A sub-buffer over bytes [origin, origin + bytes) of this buffer (clCreateSubBuffer); origin
  // must be a multiple of the device's base-address alignment (DeviceInfo).
  Buffer Region(size_t origin, size_t bytes) const;
  explicit operator bool() const { return static_cast<bool>(handle_); }

 private:
  internal::Handle<cl_mem, clRetainMemObject, clReleaseMemObject> handle_;
  size_t bytes_ = 0;
};

class Event {
 public:
  Event() = default;
  explicit Event(cl_event event) : handle_(event) {}  // takes ownership
  cl_event get() const { return handle_.get(); }
  void Wait() const;
  // Start-to-end time in seconds (needs a queue created with profiling).
  double Seconds() const;

 private:
  internal::Handle<cl_event, clRetainEvent, clReleaseEvent> handle_;
};

class Program {
 public:
  Program() = default;
  // Builds `source` with `options`. On failure throws silk::Error naming `label` (e.g. the .cl
  // file) with the build log: "clBuildProgram failed: CL_BUILD_PROGRAM_FAILURE for x.cl: ...".
  Program(const Context& context, const std::string& source, const std::string& options,
          const std::string& label);
  // A program from the device binary Binary() returned in an earlier process (same device and
  // driver); an empty Program when the driver refuses it (the caller then builds from source).
  static Program FromBinary(const Context& context, const std::string& binary,
                            const std::string& options);
  // The program's device binary (CL_PROGRAM_BINARIES); empty if the driver gives none.
  std::string Binary() const;
  cl_program get() const { return handle_.get(); }
  explicit operator bool() const { return handle_.get() != nullptr; }

 private:
  internal::Handle<cl_program, clRetainProgram, clReleaseProgram> handle_;
};

// A __local memory argument of `bytes` bytes.
struct LocalBytes {
  size_t bytes;
};

class Kernel {
 public:
  Kernel() = default;
  Kernel(const Program& program, const char* name);
  cl_kernel get() const { return handle_.get(); }
  const std::string& name() const { return name_; }

  // Sets argument `index` from a Buffer (cl_mem), a LocalBytes, or a trivially copyable value
  // (int, float, cl_uint, ...). The type must match the kernel's parameter exactly.
  void SetArg(cl_uint index, const Buffer& buffer);
  void SetArg(cl_uint index, LocalBytes local);
  template <typename T>
  void SetArg(cl_uint index, const T& value) {
    static_assert(std::is_trivially_copyable_v<T>, "kernel arguments must be plain values");
    SetRaw(index, sizeof(T), &value);
  }
  // Sets all arguments in order: kernel.SetArgs(buffer, offset, n, 1.0f).
  template <typename... Args>
  void SetArgs(const Args&... args) {
    cl_uint index = 0;
    (SetArg(index++, args), ...);
  }
  // CL_KERNEL_WORK_GROUP_SIZE on `device`: the largest local size this kernel may use.
  size_t MaxWorkGroupSize(cl_device_id device) const;

 private:
  void SetRaw(cl_uint index, size_t size, const void* value);
  internal::Handle<cl_kernel, clRetainKernel, clReleaseKernel> handle_;
  std::string name_;
};

class Queue {
 public:
  Queue() = default;
  Queue(const Context& context, bool profiling = false);
  cl_command_queue get() const { return handle_.get(); }
  void Finish() const;
  void Flush() const;
  // Blocking copies between host memory and a buffer (byte offsets).
  void Write(const Buffer& buffer, size_t offset_bytes, size_t bytes, const void* host) const;
  void Read(const Buffer& buffer, size_t offset_bytes, size_t bytes, void* host) const;
  void Copy(const Buffer& src, size_t src_offset_bytes, const Buffer& dst, size_t dst_offset_bytes,
            size_t bytes) const;

  // Enqueues `kernel` over an N-D range (1..3 dims). `local` empty lets the driver choose;
  // otherwise each global size must be a multiple of the matching local size.
  Event Enqueue(const Kernel& kernel, const std::vector<size_t>& global,
                const std::vector<size_t>& local = {}) const;

 private:
  internal::Handle<cl_command_queue, clRetainCommandQueue, clReleaseCommandQueue> handle_;
};

// Device queries.
std::string DeviceString(cl_device_id device, cl_device_info what);
std::string PlatformString(cl_platform_id platform, cl_platform_info what);
template <typename T>
T DeviceValue(cl_device_id device, cl_device_info what) {
  T value{};
  SILK_CL_CHECK(clGetDeviceInfo(device, what, sizeof(T), &value, nullptr));
  return value;
}

}  // namespace silk::cl
