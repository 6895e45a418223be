#include "lib/compute/cl_runtime.h"

#include <string>

namespace silk::cl {

const char* ErrorName(cl_int code) {
  switch (code) {
#define SILK_CL_ERROR_CASE(name) \
  case name:                     \
    return #name;
    SILK_CL_ERROR_CASE(CL_SUCCESS)
    SILK_CL_ERROR_CASE(CL_DEVICE_NOT_FOUND)
    SILK_CL_ERROR_CASE(CL_DEVICE_NOT_AVAILABLE)
    SILK_CL_ERROR_CASE(CL_COMPILER_NOT_AVAILABLE)
    SILK_CL_ERROR_CASE(CL_MEM_OBJECT_ALLOCATION_FAILURE)
    SILK_CL_ERROR_CASE(CL_OUT_OF_RESOURCES)
    SILK_CL_ERROR_CASE(CL_OUT_OF_HOST_MEMORY)
    SILK_CL_ERROR_CASE(CL_PROFILING_INFO_NOT_AVAILABLE)
    SILK_CL_ERROR_CASE(CL_MEM_COPY_OVERLAP)
    SILK_CL_ERROR_CASE(CL_IMAGE_FORMAT_MISMATCH)
    SILK_CL_ERROR_CASE(CL_IMAGE_FORMAT_NOT_SUPPORTED)
    SILK_CL_ERROR_CASE(CL_BUILD_PROGRAM_FAILURE)
    SILK_CL_ERROR_CASE(CL_MAP_FAILURE)
    SILK_CL_ERROR_CASE(CL_MISALIGNED_SUB_BUFFER_OFFSET)
    SILK_CL_ERROR_CASE(CL_EXEC_STATUS_ERROR_FOR_EVENTS_IN_WAIT_LIST)
    SILK_CL_ERROR_CASE(CL_COMPILE_PROGRAM_FAILURE)
    SILK_CL_ERROR_CASE(CL_LINKER_NOT_AVAILABLE)
    SILK_CL_ERROR_CASE(CL_LINK_PROGRAM_FAILURE)
    SILK_CL_ERROR_CASE(CL_DEVICE_PARTITION_FAILED)
    SILK_CL_ERROR_CASE(CL_KERNEL_ARG_INFO_NOT_AVAILABLE)
    SILK_CL_ERROR_CASE(CL_INVALID_VALUE)
    SILK_CL_ERROR_CASE(CL_INVALID_DEVICE_TYPE)
    SILK_CL_ERROR_CASE(CL_INVALID_PLATFORM)
    SILK_CL_ERROR_CASE(CL_INVALID_DEVICE)
    SILK_CL_ERROR_CASE(CL_INVALID_CONTEXT)
    SILK_CL_ERROR_CASE(CL_INVALID_QUEUE_PROPERTIES)
    SILK_CL_ERROR_CASE(CL_INVALID_COMMAND_QUEUE)
    SILK_CL_ERROR_CASE(CL_INVALID_HOST_PTR)
    SILK_CL_ERROR_CASE(CL_INVALID_MEM_OBJECT)
    SILK_CL_ERROR_CASE(CL_INVALID_IMAGE_FORMAT_DESCRIPTOR)
    SILK_CL_ERROR_CASE(CL_INVALID_IMAGE_SIZE)
    SILK_CL_ERROR_CASE(CL_INVALID_SAMPLER)
    SILK_CL_ERROR_CASE(CL_INVALID_BINARY)
    SILK_CL_ERROR_CASE(CL_INVALID_BUILD_OPTIONS)
    SILK_CL_ERROR_CASE(CL_INVALID_PROGRAM)
    SILK_CL_ERROR_CASE(CL_INVALID_PROGRAM_EXECUTABLE)
    SILK_CL_ERROR_CASE(CL_INVALID_KERNEL_NAME)
    SILK_CL_ERROR_CASE(CL_INVALID_KERNEL_DEFINITION)
    SILK_CL_ERROR_CASE(CL_INVALID_KERNEL)
    SILK_CL_ERROR_CASE(CL_INVALID_ARG_INDEX)
    SILK_CL_ERROR_CASE(CL_INVALID_ARG_VALUE)
    SILK_CL_ERROR_CASE(CL_INVALID_ARG_SIZE)
    SILK_CL_ERROR_CASE(CL_INVALID_KERNEL_ARGS)
    SILK_CL_ERROR_CASE(CL_INVALID_WORK_DIMENSION)
    SILK_CL_ERROR_CASE(CL_INVALID_WORK_GROUP_SIZE)
    SILK_CL_ERROR_CASE(CL_INVALID_WORK_ITEM_SIZE)
    SILK_CL_ERROR_CASE(CL_INVALID_GLOBAL_OFFSET)
    SILK_CL_ERROR_CASE(CL_INVALID_EVENT_WAIT_LIST)
    SILK_CL_ERROR_CASE(CL_INVALID_EVENT)
    SILK_CL_ERROR_CASE(CL_INVALID_OPERATION)
    SILK_CL_ERROR_CASE(CL_INVALID_GL_OBJECT)
    SILK_CL_ERROR_CASE(CL_INVALID_BUFFER_SIZE)
    SILK_CL_ERROR_CASE(CL_INVALID_MIP_LEVEL)
    SILK_CL_ERROR_CASE(CL_INVALID_GLOBAL_WORK_SIZE)
    SILK_CL_ERROR_CASE(CL_INVALID_PROPERTY)
    SILK_CL_ERROR_CASE(CL_INVALID_IMAGE_DESCRIPTOR)
    SILK_CL_ERROR_CASE(CL_INVALID_COMPILER_OPTIONS)
    SILK_CL_ERROR_CASE(CL_INVALID_LINKER_OPTIONS)
    SILK_CL_ERROR_CASE(CL_INVALID_DEVICE_PARTITION_COUNT)
#undef SILK_CL_ERROR_CASE
    case -1001:
      return "CL_PLATFORM_NOT_FOUND_KHR";
    default: {
      thread_local std::string unknown;
      unknown = "CL_ERROR(" + std::to_string(code) + ")";
      return unknown.c_str();
    }
  }
}

void Check(cl_int code, const char* call) {
  if (code != CL_SUCCESS) {
    std::string name(call);
    // "clFinish(queue)" -> "clFinish" keeps messages to the call's name.
    const size_t paren = name.find('(');
    if (paren != std::string::npos) name.resize(paren);
    throw Error(name + " failed: " + ErrorName(code));
  }
}

Context::Context(cl_device_id device) : device_(device) {
  cl_int err = CL_SUCCESS;
  cl_context context = clCreateContext(nullptr, 1, &device, nullptr, nullptr, &err);
  Check(err, "clCreateContext");
  handle_ = decltype(handle_)(context);
}

Buffer Buffer::Region(size_t origin, size_t bytes) const {
  if (bytes == 0 || origin + bytes > bytes_)
    throw Error("clCreateSubBuffer failed: region " + std::to_string(origin) + "+" +
                std::to_string(bytes) + " outside a buffer of " + std::to_string(bytes_) +
                " bytes");
  const cl_buffer_region region{origin, bytes};
  cl_int err = CL_SUCCESS;
  cl_mem mem = clCreateSubBuffer(handle_.get(), 0, CL_BUFFER_CREATE_TYPE_REGION, &region, &err);
  Check(err, "clCreateSubBuffer");
  Buffer sub;
  sub.handle_ = decltype(handle_)(mem);
  sub.bytes_ = bytes;
  return sub;
}

Buffer::Buffer(const Context& context, size_t bytes, cl_mem_flags flags) : bytes_(bytes) {
  if (bytes == 0) throw Error("clCreateBuffer failed: a buffer of 0 bytes was requested");
  cl_int err = CL_SUCCESS;
  cl_mem mem = clCreateBuffer(context.get(), flags, bytes, nullptr, &err);
  if (err != CL_SUCCESS) {
    throw Error(std::string("clCreateBuffer failed: ") + ErrorName(err) + " (" +
                std::to_string(bytes) + " bytes)");
  }
  handle_ = decltype(handle_)(mem);
}

void Event::Wait() const {
  cl_event e = get();
  SILK_CL_CHECK(clWaitForEvents(1, &e));
}

double Event::Seconds() const {
  cl_ulong start = 0, end = 0;
  SILK_CL_CHECK(
      clGetEventProfilingInfo(get(), CL_PROFILING_COMMAND_START, sizeof(start), &start, nullptr));
  SILK_CL_CHECK(
      clGetEventProfilingInfo(get(), CL_PROFILING_COMMAND_END, sizeof(end), &end, nullptr));
  return static_cast<double>(end - start) * 1e-9;
}

Program::Program(const Context& context, const std::string& source, const std::string& options,
                 const std::string& label) {
  cl_int err = CL_SUCCESS;
  const char* text = source.c_str();
  const size_t length = source.size();
  cl_program program = clCreateProgramWithSource(context.get(), 1, &text, &length, &err);
  if (err != CL_SUCCESS) {
    throw Error(std::string("clCreateProgramWithSource failed: ") + ErrorName(err) + " for " +
                label);
  }
  handle_ = decltype(handle_)(program);
  cl_device_id device = context.device();
  err = clBuildProgram(program, 1, &device, options.c_str(), nullptr, nullptr);
  if (err != CL_SUCCESS) {
    size_t log_size = 0;
    std::string log;
    if (clGetProgramBuildInfo(program, device, CL_PROGRAM_BUILD_LOG, 0, nullptr, &log_size) ==
            CL_SUCCESS &&
        log_size > 1) {
      log.resize(log_size);
      clGetProgramBuildInfo(program, device, CL_PROGRAM_BUILD_LOG, log_size, log.data(), nullptr);
      while (!log.empty() && (log.back() == '\0' || log.back() == '\n')) log.pop_back();
    }
    throw Error(std::string("clBuildProgram failed: ") + ErrorName(err) + " for " + label +
                (log.empty() ? "" : ": " + log));
  }
}

Program Program::FromBinary(const Context& context, const std::string& binary,
                            const std::string& options) {
  Program result;
  if (binary.empty()) return result;
  cl_device_id device = context.device();
  const size_t length = binary.size();
  const auto* bytes = reinterpret_cast<const unsigned char*>(binary.data());
  cl_int status = CL_SUCCESS, err = CL_SUCCESS;
  cl_program program =
      clCreateProgramWithBinary(context.get(), 1, &device, &length, &bytes, &status, &err);
  if (err != CL_SUCCESS || status != CL_SUCCESS || !program) {
    if (program) clReleaseProgram(program);
    return result;
  }
  result.handle_ = decltype(result.handle_)(program);
  if (clBuildProgram(program, 1, &device, options.c_str(), nullptr, nullptr) != CL_SUCCESS)
    return Program();
  return result;
}

std::string Program::Binary() const {
  size_t size = 0;
  if (clGetProgramInfo(get(), CL_PROGRAM_BINARY_SIZES, sizeof size, &size, nullptr) != CL_SUCCESS ||
      size == 0)
    return "";
  std::string binary(size, '\0');
  unsigned char* data = reinterpret_cast<unsigned char*>(binary.data());
  if (clGetProgramInfo(get(), CL_PROGRAM_BINARIES, sizeof data, &data, nullptr) != CL_SUCCESS)
    return "";
  return binary;
}

Kernel::Kernel(const Program& program, const char* name) : name_(name) {
  cl_int err = CL_SUCCESS;
  cl_kernel kernel = clCreateKernel(program.get(), name, &err);
  if (err != CL_SUCCESS) {
    throw Error(std::string("clCreateKernel failed: ") + ErrorName(err) + " for kernel " + name);
  }
  handle_ = decltype(handle_)(kernel);
}

void Kernel::SetArg(cl_uint index, const Buffer& buffer) {
  cl_mem mem = buffer.get();
  SetRaw(index, sizeof(cl_mem), &mem);
}

void Kernel::SetArg(cl_uint index, LocalBytes local) { SetRaw(index, local.bytes, nullptr); }

void Kernel::SetRaw(cl_uint index, size_t size, const void* value) {
  const cl_int err = clSetKernelArg(get(), index, size, value);
  if (err != CL_SUCCESS) {
    throw Error(std::string("clSetKernelArg failed: ") + ErrorName(err) + " for argument " +
                std::to_string(index) + " of kernel " + name_);
  }
}

size_t Kernel::MaxWorkGroupSize(cl_device_id device) const {
  size_t size = 0;
  SILK_CL_CHECK(clGetKernelWorkGroupInfo(get(), device, CL_KERNEL_WORK_GROUP_SIZE, sizeof(size),
                                         &size, nullptr));
  return size;
}

Queue::Queue(const Context& context, bool profiling) {
  cl_int err = CL_SUCCESS;
  // clCreateCommandQueue is deprecated in 2.0 but is the 1.2 API (CL_USE_DEPRECATED_OPENCL_1_2).
  cl_command_queue queue = clCreateCommandQueue(context.get(), context.device(),
                                                profiling ? CL_QUEUE_PROFILING_ENABLE : 0, &err);
  Check(err, "clCreateCommandQueue");
  handle_ = decltype(handle_)(queue);
}

void Queue::Finish() const { SILK_CL_CHECK(clFinish(get())); }
void Queue::Flush() const { SILK_CL_CHECK(clFlush(get())); }

void Queue::Write(const Buffer& buffer, size_t offset_bytes, size_t bytes, const void* host) const {
  if (bytes == 0) return;
  SILK_CL_CHECK(clEnqueueWriteBuffer(get(), buffer.get(), CL_TRUE, offset_bytes, bytes, host, 0,
                                     nullptr, nullptr));
}

void Queue::Read(const Buffer& buffer, size_t offset_bytes, size_t bytes, void* host) const {
  if (bytes == 0) return;
  SILK_CL_CHECK(clEnqueueReadBuffer(get(), buffer.get(), CL_TRUE, offset_bytes, bytes, host, 0,
                                    nullptr, nullptr));
}

void Queue::Copy(const Buffer& src, size_t src_offset_bytes, const Buffer& dst,
                 size_t dst_offset_bytes, size_t bytes) const {
  if (bytes == 0) return;
  SILK_CL_CHECK(clEnqueueCopyBuffer(get(), src.get(), dst.get(), src_offset_bytes, dst_offset_bytes,
                                    bytes, 0, nullptr, nullptr));
}

Event Queue::Enqueue(const Kernel& kernel, const std::vector<size_t>& global,
                     const std::vector<size_t>& local) const {
  if (global.empty() || global.size() > 3 || (!local.empty() && local.size() != global.size())) {
    throw Error("clEnqueueNDRangeKernel failed: bad range dimensions for kernel " + kernel.name());
  }
  cl_event event = nullptr;
  const cl_int err = clEnqueueNDRangeKernel(
      get(), kernel.get(), static_cast<cl_uint>(global.size()), nullptr, global.data(),
      local.empty() ? nullptr : local.data(), 0, nullptr, &event);
  if (err != CL_SUCCESS) {
    throw Error(std::string("clEnqueueNDRangeKernel failed: ") + ErrorName(err) + " for kernel " +
                kernel.name());
  }
  return Event(event);
}

std::string DeviceString(cl_device_id device, cl_device_info what) {
  size_t size = 0;
  SILK_CL_CHECK(clGetDeviceInfo(device, what, 0, nullptr, &size));
  std::string text(size, '\0');
  SILK_CL_CHECK(clGetDeviceInfo(device, what, size, text.data(), nullptr));
  while (!text.empty() && (text.back() == '\0' || text.back() == ' ')) text.pop_back();
  return text;
}

std::string PlatformString(cl_platform_id platform, cl_platform_info what) {
  size_t size = 0;
  SILK_CL_CHECK(clGetPlatformInfo(platform, what, 0, nullptr, &size));
  std::string text(size, '\0');
  SILK_CL_CHECK(clGetPlatformInfo(platform, what, size, text.data(), nullptr));
  while (!text.empty() && (text.back() == '\0' || text.back() == ' ')) text.pop_back();
  return text;
}

}  // namespace silk::cl
