// The OpenCL runtime: errors, device choice, program cache, tensors and views, the arena,
// element-wise kernels and the CLBlast GEMM wrappers, against double CPU references.

#include "lib/compute/cl_runtime.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <functional>
#include <limits>

#include "lib/compute/device.h"
#include "lib/compute/elementwise.h"
#include "lib/compute/gemm.h"
#include "lib/compute/program_cache.h"
#include "lib/compute/tensor.h"
#include "tests/cl_harness.h"

namespace silk {
namespace {

using test::Rt;

std::string MessageOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(ClRuntime, ErrorNamesAndCheck) {
  EXPECT_STREQ(cl::ErrorName(CL_BUILD_PROGRAM_FAILURE), "CL_BUILD_PROGRAM_FAILURE");
  EXPECT_STREQ(cl::ErrorName(CL_INVALID_KERNEL_NAME), "CL_INVALID_KERNEL_NAME");
  EXPECT_STREQ(cl::ErrorName(-12345), "CL_ERROR(-12345)");
  EXPECT_EQ(MessageOf([] { SILK_CL_CHECK(clFinish(nullptr)); }),
            "clFinish failed: CL_INVALID_COMMAND_QUEUE");
  EXPECT_NO_THROW(cl::Check(CL_SUCCESS, "clFinish"));
}

TEST(ClRuntime, ListsAndSelectsDevices) {
  const std::vector<cl::DeviceInfo> devices = cl::ListDevices();
  ASSERT_FALSE(devices.empty());
  for (const cl::DeviceInfo& d : devices) {
    EXPECT_FALSE(d.device_name.empty());
    EXPECT_GT(d.global_memory_bytes, 0u);
    EXPECT_GT(d.compute_units, 0u);
  }
  // Case-insensitive substring of the device or platform name.
  std::string upper = devices.front().device_name.substr(0, 4);
  for (char& c : upper) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  EXPECT_EQ(cl::SelectDevice(upper).device, devices.front().device);
  const std::string message = MessageOf([] { cl::SelectDevice("no-such-device-xyz"); });
  EXPECT_NE(message.find("no OpenCL device matches 'no-such-device-xyz'"), std::string::npos)
      << message;
}

// mpirun -np N silk train: which device each local rank drives (lib/compute/device.h).
TEST(ClRuntime, SelectsADevicePerLocalRank) {
  const std::vector<cl::DeviceInfo> devices = cl::ListDevices();
  ASSERT_FALSE(devices.empty());
  const cl::DeviceInfo& first = devices.front();
  const std::string name = first.device_name.substr(0, 4);
  // Rank 0 gets what one process gets; one device that matches is shared by every rank.
  EXPECT_EQ(cl::SelectDeviceForRank("", 0).device, cl::SelectDevice("").device);
  auto lower = [](std::string text) {
    for (char& c : text) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return text;
  };
  std::vector<cl::DeviceInfo> matches;  // case-insensitive, as SelectDevice
  for (const cl::DeviceInfo& d : devices)
    if (lower(d.device_name).find(lower(name)) != std::string::npos ||
        lower(d.platform_name).find(lower(name)) != std::string::npos)
      matches.push_back(d);
  for (int rank = 0; rank < 5; ++rank)
    EXPECT_EQ(cl::SelectDeviceForRank(name, rank).device, matches[rank % matches.size()].device)
        << rank;
  // A list: local rank i takes entry i mod the entries.
  const std::string list = name + ",no-such-device-xyz";
  EXPECT_EQ(cl::SelectDeviceForRank(list, 0).device, first.device);
  EXPECT_EQ(cl::SelectDeviceForRank(list, 2).device, first.device);
  const std::string message = MessageOf([&] { cl::SelectDeviceForRank(list, 3); });
  EXPECT_NE(message.find("no OpenCL device matches 'no-such-device-xyz'"), std::string::npos)
      << message;
}

TEST(ClRuntime, BuildFailureNamesFileAndLog) {
  const std::string message = MessageOf([] {
    cl::Program(Rt().context(), "__kernel void broken(__global float* x) { x[0] = y; }", "",
                "cl_kernels/broken.cl");
  });
  EXPECT_EQ(
      message.rfind("clBuildProgram failed: CL_BUILD_PROGRAM_FAILURE for cl_kernels/broken.cl", 0),
      0u)
      << message;
  EXPECT_NE(message.find("y"), std::string::npos);  // the compiler log names the symbol
  EXPECT_NE(MessageOf([] {
              cl::GetProgram(Rt().context(), "missing.cl");
            }).find("no embedded OpenCL kernel file cl_kernels/missing.cl"),
            std::string::npos);
  EXPECT_NE(MessageOf([] {
              Rt().GetKernel("elementwise.cl", "no_such_kernel");
            }).find("clCreateKernel failed: CL_INVALID_KERNEL_NAME"),
            std::string::npos);
}

TEST(ClRuntime, ProgramsAreBuiltOncePerDefines) {
  cl::GetProgram(Rt().context(), "elementwise.cl");
  const int before = cl::BuiltProgramCount();
  cl::GetProgram(Rt().context(), "elementwise.cl");
  cl::Kernel a = Rt().GetKernel("elementwise.cl", "fill");
  EXPECT_EQ(cl::BuiltProgramCount(), before);
  cl::GetProgram(Rt().context(), "elementwise.cl", "#define SILK_TEST_VARIANT 1\n");
  EXPECT_EQ(cl::BuiltProgramCount(), before + 1);
  cl::Kernel b = Rt().GetKernel("elementwise.cl", "fill");
  EXPECT_EQ(a.get(), b.get());
}

TEST(ClTensor, ViewsShareTheBuffer) {
  std::vector<float> host(3 * 5);
  for (size_t i = 0; i < host.size(); ++i) host[i] = static_cast<float>(i);
  Tensor t = test::UploadTensor({3, 5}, host);
  EXPECT_TRUE(t.contiguous());
  Tensor cols = t.Slice(1, 1, 3);  // columns 1..3 of every row
  EXPECT_FALSE(cols.contiguous());
  EXPECT_EQ(cols.ShapeString(), "(3, 3)");
  EXPECT_EQ(Download(Rt(), cols), (std::vector<float>{1, 2, 3, 6, 7, 8, 11, 12, 13}));
  Tensor row = t.Select(0, 2);
  EXPECT_EQ(row.rank, 1);
  EXPECT_EQ(Download(Rt(), row), (std::vector<float>{10, 11, 12, 13, 14}));
  // Writing through a strided view changes only the viewed elements.
  Upload(Rt(), cols, std::vector<float>(9, -1.0f));
  EXPECT_EQ(Download(Rt(), t),
            (std::vector<float>{0, -1, -1, -1, 4, 5, -1, -1, -1, 9, 10, -1, -1, -1, 14}));
  Tensor flat = t.Reshape({-1});
  EXPECT_EQ(flat.numel(), 15);
  EXPECT_EQ(flat.buffer.get(), t.buffer.get());
  EXPECT_THROW(cols.Reshape({9}), Error);
  EXPECT_THROW(t.Slice(0, 2, 2), Error);
  EXPECT_THROW(t.Reshape({4, 4}), Error);
}

TEST(ClTensor, ArenaReusesMemoryAfterReset) {
  Arena arena(Rt(), 4096);
  Tensor a = arena.Alloc({7, 13});  // 364 bytes -> 512 aligned
  Tensor b = arena.Alloc({600});    // 2400 bytes
  Tensor c = arena.Alloc({2000});   // bigger than the chunk: a chunk of its own
  EXPECT_EQ(a.buffer.get(), b.buffer.get());
  EXPECT_EQ(b.offset * 4 % 256, 0);
  EXPECT_NE(c.buffer.get(), a.buffer.get());
  const size_t reserved = arena.reserved_bytes();
  arena.Reset();
  arena.set_growth_allowed(false);
  Tensor a2 = arena.Alloc({7, 13});
  Tensor b2 = arena.Alloc({600});
  Tensor c2 = arena.Alloc({2000});
  EXPECT_EQ(a2.buffer.get(), a.buffer.get());
  EXPECT_EQ(a2.offset, a.offset);
  EXPECT_EQ(b2.offset, b.offset);
  EXPECT_EQ(c2.buffer.get(), c.buffer.get());
  EXPECT_EQ(arena.reserved_bytes(), reserved);
  EXPECT_THROW(arena.Alloc({100000}), Error);  // frozen: would need a new buffer
  const Arena::Mark mark = arena.mark();
  arena.Rewind(mark);
  EXPECT_EQ(arena.mark().offset_bytes, mark.offset_bytes);
}

TEST(ClElementwise, FillAddScaleAccumulate) {
  std::vector<float> ha, hb;
  Tensor a = test::RandomTensor({41, 13}, 1, &ha);
  Tensor b = test::RandomTensor({41, 13}, 2, &hb);
  Tensor out = MakeTensor(Rt(), {41, 13});
  Add(Rt(), a, b, out);
  std::vector<double> want(ha.size());
  for (size_t i = 0; i < ha.size(); ++i) want[i] = double(ha[i]) + double(hb[i]);
  const double add_error = test::RelativeError(Download(Rt(), out), want);
  test::Report("add", add_error);
  EXPECT_LE(add_error, 1e-7);
  Scale(Rt(), out, -0.5f, out);
  Accumulate(Rt(), out, a, 2.0f);  // -0.5 (a + b) + 2 a
  for (size_t i = 0; i < ha.size(); ++i) want[i] = -0.5 * (double(ha[i]) + hb[i]) + 2.0 * ha[i];
  const double error = test::RelativeError(Download(Rt(), out), want);
  test::Report("scale + accumulate", error);
  EXPECT_LE(error, 1e-6);
  // A view in the middle of a buffer: only its elements change.
  Tensor middle = a.Reshape({-1}).Slice(0, 5, 7);
  Fill(Rt(), middle, 3.5f);
  const std::vector<float> after = Download(Rt(), a);
  for (size_t i = 0; i < after.size(); ++i) {
    EXPECT_EQ(after[i], (i >= 5 && i < 12) ? 3.5f : ha[i]) << i;
  }
  EXPECT_THROW(Add(Rt(), a, MakeTensor(Rt(), {3}), out), Error);
}

TEST(ClGemm, MatchesDoubleReferenceWithTransposesAndViews) {
  const int64_t m = 41, k = 37, n = 13;
  std::vector<float> ha, hb, hc;
  Tensor a = test::RandomTensor({m, k}, 10, &ha);
  Tensor bt = test::RandomTensor({n, k}, 11, &hb);  // used transposed: (k, n)
  Tensor c = test::RandomTensor({m, n}, 12, &hc);
  // c = 0.5 * a * bt^T + 2 c
  Gemm(Rt(), Transpose::kNo, Transpose::kYes, 0.5f, a, bt, 2.0f, c);
  std::vector<double> want = test::MatMulTransB(test::ToDouble(ha), test::ToDouble(hb), m, k, n);
  for (size_t i = 0; i < want.size(); ++i) want[i] = 0.5 * want[i] + 2.0 * hc[i];
  const double error = test::RelativeError(Download(Rt(), c), want);
  test::Report("gemm NT 41x37x13", error);
  EXPECT_LE(error, 1e-5);

  // a^T (k, m) * c (m, n) into a column slice of a wider matrix, beta = 0 over NaN.
  Tensor wide = MakeTensor(Rt(), {k, n + 5});
  Fill(Rt(), wide, std::numeric_limits<float>::quiet_NaN());
  Tensor view = wide.Slice(1, 2, n);
  const std::vector<float> hc2 = Download(Rt(), c);
  Gemm(Rt(), Transpose::kYes, Transpose::kNo, 1.0f, a, c, 0.0f, view);
  std::vector<double> at(k * m);
  for (int64_t i = 0; i < m; ++i)
    for (int64_t p = 0; p < k; ++p) at[p * m + i] = ha[i * k + p];
  want = test::MatMul(at, test::ToDouble(hc2), k, m, n);
  const double error_tn = test::RelativeError(Download(Rt(), view), want);
  test::Report("gemm TN 37x41x13 into a strided view", error_tn);
  EXPECT_LE(error_tn, 1e-5);
  const std::vector<float> all = Download(Rt(), wide);
  EXPECT_TRUE(std::isnan(all[0]));  // outside the view: untouched

  EXPECT_THROW(Gemm(Rt(), Transpose::kNo, Transpose::kNo, 1.0f, a, bt, 0.0f, c), Error);
}

TEST(ClGemm, BatchedMatchesPerBatchReferenceAndIsDeterministic) {
  const int64_t batch = 3, m = 7, k = 13, n = 7;
  std::vector<float> ha, hb;
  Tensor a = test::RandomTensor({batch, m, k}, 20, &ha);
  Tensor b = test::RandomTensor({batch, n, k}, 21, &hb);
  Tensor c = MakeTensor(Rt(), {batch, m, n});
  GemmBatched(Rt(), Transpose::kNo, Transpose::kYes, 1.0f, a, b, 0.0f, c);
  const std::vector<float> got = Download(Rt(), c);
  std::vector<double> want;
  for (int64_t i = 0; i < batch; ++i) {
    std::vector<double> ai(ha.begin() + i * m * k, ha.begin() + (i + 1) * m * k);
    std::vector<double> bi(hb.begin() + i * n * k, hb.begin() + (i + 1) * n * k);
    std::vector<double> ci = test::MatMulTransB(ai, bi, m, k, n);
    want.insert(want.end(), ci.begin(), ci.end());
  }
  const double error = test::RelativeError(got, want);
  test::Report("gemm batched 3x(7x13x7)", error);
  EXPECT_LE(error, 1e-5);
  GemmBatched(Rt(), Transpose::kNo, Transpose::kYes, 1.0f, a, b, 0.0f, c);
  EXPECT_TRUE(test::BitwiseEqual(Download(Rt(), c), got));
}

}  // namespace
}  // namespace silk
