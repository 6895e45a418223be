// CLBlast tuning (lib/compute/clblast_tuning.h): the shipped defaults parse and match PoCL's CPU
// device, a cache file overrides them, a malformed one is ignored with a warning, and GEMMs with
// the tuned parameters applied equal a double reference at model shapes.

#include <gtest/gtest.h>

#include <cstdlib>
#include <string>

#include "lib/compute/clblast_tuner.h"
#include "lib/compute/clblast_tuning.h"
#include "lib/compute/gemm.h"
#include "lib/util/atomic_file.h"
#include "lib/util/error.h"
#include "tests/cl_harness.h"

namespace silk {
namespace {

const std::string kPoclPlatform = "Portable Computing Language";
const std::string kPoclDevice = "pthread-skylake-avx512-AMD EPYC";
const std::string kPoclVersion = "OpenCL 3.0 PoCL HSTR: pthread-x86_64-pc-linux-gnu-skylake-avx512";

std::string TmpPath(const std::string& name) { return test::TmpDir() + "/" + name; }

const char kCacheFile[] = R"({"format": "silk-clblast-tuning", "version": 1, "entries": [
  {"name": "other device", "device": "some GPU", "kernels": {"GemmRoutine": {"XGEMM_MIN_INDIRECT_SIZE": 7}}},
  {"name": "this device", "platform_contains": "Portable", "device": "pthread-skylake-avx512-AMD EPYC",
   "kernels": {"GemmRoutine": {"XGEMM_MIN_INDIRECT_SIZE": 9}}}]})";

TEST(TuningFile, ShippedDefaultsParseAndMatchPoclCpuDevicesOnX86_64) {
  const std::vector<TuningEntry> entries =
      ParseTuningFile(ShippedTuningText(), ShippedTuningName());
  ASSERT_FALSE(entries.empty());
  const TuningEntry& e = entries[0];
  EXPECT_TRUE(e.Matches(kPoclPlatform, kPoclDevice, kPoclVersion));
  EXPECT_TRUE(
      e.Matches(kPoclPlatform, "pthread-znver4", "OpenCL 3.0 PoCL HSTR: pthread-x86_64-pc"));
  EXPECT_FALSE(e.Matches("NVIDIA CUDA", "NVIDIA H100", "OpenCL 3.0 CUDA"));
  EXPECT_FALSE(e.Matches(kPoclPlatform, "cuda-sm_90", "OpenCL 3.0 PoCL HSTR: CUDA-sm_90"));
  EXPECT_FALSE(e.Matches(kPoclPlatform, "pthread-cortex-a76",
                         "OpenCL 3.0 PoCL HSTR: pthread-aarch64-unknown-linux-gnu-cortex-a76"));
  // CLBlast wants every parameter of a kernel: the 16 of Xgemm.
  ASSERT_EQ(e.kernels.count("Xgemm"), 1u);
  EXPECT_EQ(e.kernels.at("Xgemm").size(), 16u);
  EXPECT_EQ(e.kernels.at("Xgemm").at("MWG"), 64u);
  EXPECT_EQ(e.kernels.at("GemmRoutine").at("XGEMM_MIN_INDIRECT_SIZE"), 64u);

  const ClblastTuning t = FindClblastTuning(kPoclPlatform, kPoclDevice, kPoclVersion, "");
  EXPECT_EQ(t.source, "shipped defaults pocl-x86_64.json (entry pocl-pthread-x86_64)");
  EXPECT_TRUE(t.warning.empty());
  EXPECT_EQ(t.kernels, e.kernels);
  const ClblastTuning none = FindClblastTuning("NVIDIA CUDA", "NVIDIA H100", "OpenCL 3.0", "");
  EXPECT_TRUE(none.kernels.empty());
  EXPECT_EQ(none.source, "none (CLBlast's own database)");
}

TEST(TuningFile, CacheFileOverridesTheShippedDefaults) {
  const std::string path = TmpPath("tuning_cache.json");
  WriteFileAtomically(path, kCacheFile);
  const ClblastTuning t = FindClblastTuning(kPoclPlatform, kPoclDevice, kPoclVersion, path);
  EXPECT_EQ(t.source, "cache file " + path + " (entry this device)");
  ASSERT_EQ(t.kernels.size(), 1u);
  EXPECT_EQ(t.kernels.at("GemmRoutine").at("XGEMM_MIN_INDIRECT_SIZE"), 9u);
  EXPECT_TRUE(t.warning.empty());
  // A cache for other devices only: the shipped defaults.
  const ClblastTuning other =
      FindClblastTuning(kPoclPlatform, "pthread-other", "pthread-x86_64", path);
  EXPECT_EQ(other.source.rfind("shipped defaults", 0), 0u) << other.source;
  // A missing cache file is no warning (no `silk tune` yet).
  const ClblastTuning missing =
      FindClblastTuning(kPoclPlatform, kPoclDevice, kPoclVersion, TmpPath("no_such_cache.json"));
  EXPECT_EQ(missing.source.rfind("shipped defaults", 0), 0u);
  EXPECT_TRUE(missing.warning.empty());
}

TEST(TuningFile, WrittenFileRoundTrips) {
  TuningEntry e;
  e.name = "round trip";
  e.platform_contains = kPoclPlatform;
  e.device = kPoclDevice;
  e.kernels["GemmRoutine"] = {{"XGEMM_MIN_INDIRECT_SIZE", 38}};
  e.kernels["XgemmDirect"] = {{"WGD", 32}, {"MDIMCD", 16}};
  e.gemm_backend = "cpu";  // silk tune's measured choice for --gemm auto
  const std::vector<TuningEntry> back = ParseTuningFile(TuningFileText({e}), "written");
  ASSERT_EQ(back.size(), 1u);
  EXPECT_EQ(back[0].gemm_backend, "cpu");
  std::string text = TuningFileText({e});
  text.replace(text.find("\"cpu\""), 5, "\"gpu\"");
  EXPECT_THROW(ParseTuningFile(text, "bad gemm"), Error);
  EXPECT_EQ(back[0].name, e.name);
  EXPECT_EQ(back[0].device, e.device);
  EXPECT_EQ(back[0].kernels, e.kernels);
  EXPECT_TRUE(back[0].Matches(kPoclPlatform, kPoclDevice, kPoclVersion));
  EXPECT_FALSE(back[0].Matches(kPoclPlatform, "pthread-other", kPoclVersion));
}

TEST(TuningFile, MalformedCacheWarnsAndFallsBackToTheDefaults) {
  const std::string path = TmpPath("tuning_malformed.json");
  WriteFileAtomically(path, "{\"format\": \"silk-clblast-tuning\", \"version\": 1, \"entries\": [");
  const ClblastTuning t = FindClblastTuning(kPoclPlatform, kPoclDevice, kPoclVersion, path);
  EXPECT_EQ(t.source.rfind("shipped defaults", 0), 0u) << t.source;
  EXPECT_NE(t.warning.find(path), std::string::npos) << t.warning;
  EXPECT_NE(t.warning.find("not valid JSON"), std::string::npos) << t.warning;

  auto message = [](const std::string& text) {
    try {
      ParseTuningFile(text, "f.json");
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(message(R"({"format": "other", "version": 1, "entries": []})"),
            "f.json: not a silk tuning file (expected \"format\": \"silk-clblast-tuning\")");
  EXPECT_EQ(message(R"({"format": "silk-clblast-tuning", "version": 2, "entries": []})"),
            "f.json: unsupported tuning file version (expected 1)");
  EXPECT_EQ(message(R"({"format": "silk-clblast-tuning", "version": 1, "entries": [
              {"kernels": {"Xgemm": {"MWG": -4}}}]})"),
            "f.json: entry 0: Xgemm.MWG must be a non-negative integer");
  EXPECT_EQ(message(R"({"format": "silk-clblast-tuning", "version": 1, "entries": [
              {"device": 3, "kernels": {"Xgemm": {"MWG": 4}}}]})"),
            "f.json: entry 0: \"device\" must be a string");
  EXPECT_EQ(message(R"({"format": "silk-clblast-tuning", "version": 1, "entries": [{}]})"),
            "f.json: entry 0: \"kernels\" must be a non-empty object");
}

TEST(TuningFile, CachePathFromTheEnvironment) {
  EXPECT_EQ(SanitiseDeviceName("pthread-skylake-avx512-AMD EPYC 9B45/x"),
            "pthread-skylake-avx512-AMD_EPYC_9B45_x");
  setenv("SILK_TUNING_FILE", "/some/file.json", 1);
  EXPECT_EQ(TuningCachePath("dev"), "/some/file.json");
  unsetenv("SILK_TUNING_FILE");
  setenv("XDG_CACHE_HOME", "/xdg", 1);
  EXPECT_EQ(TuningCachePath("a b"), "/xdg/silk/clblast-a_b.json");
  unsetenv("XDG_CACHE_HOME");
  const char* home = std::getenv("HOME");
  if (home) {
    EXPECT_EQ(TuningCachePath("a b"), std::string(home) + "/.cache/silk/clblast-a_b.json");
  }
}

// The tuned parameters really applied (shipped defaults on PoCL's CPU device; SILK_TUNING_FILE
// points nowhere so a user's cache cannot interfere), then GEMMs against a double reference.
class TunedGemm : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    setenv("SILK_TUNING_FILE", (test::TmpDir() + "/no_tuning_cache.json").c_str(), 1);
    unsetenv("SILK_TUNING");
    const ClblastTuning& t = EnsureClblastTuning(test::Rt().device());
    std::fprintf(stderr, "[cl_tuning] %s\n", t.Describe(test::Rt().device().device_name).c_str());
  }
};

TEST_F(TunedGemm, ShippedDefaultsAppliedOnPocl) {
  const cl::DeviceInfo& d = test::Rt().device();
  const ClblastTuning& t = EnsureClblastTuning(d);
  EXPECT_TRUE(t.warning.empty()) << t.warning;
  if (d.platform_name.find("Portable") != std::string::npos &&
      d.version.find("x86_64") != std::string::npos) {
    EXPECT_EQ(t.source, "shipped defaults pocl-x86_64.json (entry pocl-pthread-x86_64)");
  }
  // The same object on every call: applied once.
  EXPECT_EQ(&t, &EnsureClblastTuning(d));
}

void CheckLinearShapes(int64_t m, int64_t n, int64_t k, uint32_t seed) {
  // y (m, n) = x (m, k) W^T as LinearForward; dW (n, k) = dy^T (n, m) x as its backward.
  std::vector<float> x, w, dy;
  Tensor tx = test::RandomTensor({m, k}, seed, &x), tw = test::RandomTensor({n, k}, seed + 1, &w);
  Tensor ty = MakeTensor(test::Rt(), {m, n});
  Gemm(test::Rt(), Transpose::kNo, Transpose::kYes, 1.0f, tx, tw, 0.0f, ty);
  const double forward = test::RelativeError(
      Download(test::Rt(), ty), test::MatMulTransB(test::ToDouble(x), test::ToDouble(w), m, k, n));
  Tensor tdy = test::RandomTensor({m, n}, seed + 2, &dy);
  Tensor tdw = MakeTensor(test::Rt(), {n, k});
  Gemm(test::Rt(), Transpose::kYes, Transpose::kNo, 1.0f, tdy, tx, 0.0f, tdw);
  std::vector<double> dyt(n * m);
  for (int64_t i = 0; i < m; ++i)
    for (int64_t j = 0; j < n; ++j) dyt[j * m + i] = dy[i * n + j];
  const double backward =
      test::RelativeError(Download(test::Rt(), tdw), test::MatMul(dyt, test::ToDouble(x), n, m, k));
  const std::string shape = std::to_string(m) + "x" + std::to_string(n) + "x" + std::to_string(k);
  test::Report("tuned gemm x W^T " + shape, forward);
  test::Report("tuned gemm dy^T x " + shape, backward);
  EXPECT_LE(forward, 1e-5) << shape;
  EXPECT_LE(backward, 1e-5) << shape;
}

TEST_F(TunedGemm, ProjectionShapesMatchDoubleReference) {
  CheckLinearShapes(164, 768, 256, 11);   // qkv of 4 windows at small
  CheckLinearShapes(123, 256, 1024, 21);  // ffn2 of 3 windows
  CheckLinearShapes(97, 131, 67, 31);     // odd sizes: padding of every dimension
  CheckLinearShapes(41, 404, 256, 41);    // input projection of one window (d_in 404)
}

TEST_F(TunedGemm, BatchedAttentionShapesMatchDoubleReference) {
  const int64_t batch = 24, t = 41, dh = 32;
  std::vector<float> q, k, p, v;
  Tensor tq = test::RandomTensor({batch, t, dh}, 51, &q);
  Tensor tk = test::RandomTensor({batch, t, dh}, 52, &k);
  Tensor logits = MakeTensor(test::Rt(), {batch, t, t});
  GemmBatched(test::Rt(), Transpose::kNo, Transpose::kYes, 0.5f, tq, tk, 0.0f, logits);
  Tensor tp = test::RandomTensor({batch, t, t}, 53, &p);
  Tensor tv = test::RandomTensor({batch, t, dh}, 54, &v);
  Tensor out = MakeTensor(test::Rt(), {batch, t, dh});
  GemmBatched(test::Rt(), Transpose::kNo, Transpose::kNo, 1.0f, tp, tv, 0.0f, out);
  std::vector<double> want_logits, want_out;
  for (int64_t b = 0; b < batch; ++b) {
    auto slice = [&](const std::vector<float>& all, int64_t size) {
      return std::vector<double>(all.begin() + b * size, all.begin() + (b + 1) * size);
    };
    for (double value : test::MatMulTransB(slice(q, t * dh), slice(k, t * dh), t, dh, t))
      want_logits.push_back(0.5 * value);
    for (double value : test::MatMul(slice(p, t * t), slice(v, t * dh), t, t, dh))
      want_out.push_back(value);
  }
  const double e1 = test::RelativeError(Download(test::Rt(), logits), want_logits);
  const double e2 = test::RelativeError(Download(test::Rt(), out), want_out);
  test::Report("tuned batched q k^T 24x41x41x32", e1);
  test::Report("tuned batched p v 24x41x32x41", e2);
  EXPECT_LE(e1, 1e-5);
  EXPECT_LE(e2, 1e-5);
}

}  // namespace
}  // namespace silk

// silk tune reads CLBlast's tuner tables (lib/compute/clblast_tuner.h): the parameter names from
// the "Parameters explored:" line, then the fastest row whose status is "results match".
TEST(ClblastTuner, ParsesTheFastestMatchingRowOfATunerTable) {
  using namespace silk::cl::tuner;
  std::vector<std::string> names;
  TunerBest best;
  const std::vector<std::string> lines = {
      "* Parameters explored: GEMMK MWG NWG KWG",
      "|   ID | total |        param |      local      |      global     |       compiles |"
      "         time | GFLOPS |            status |",
      "|    1 |    24 |    0 16 16 32 |    8    8 |   64   64 |   OK     120 ms |"
      "      2.50 ms |   12.5 | results match     |",
      "|    2 |    24 |    0 32 32 32 |    8    8 |   64   64 |   OK     130 ms |"
      "      1.25 ms |   25.0 | \x1b[32mresults match\x1b[0m |",
      "|    3 |    24 |    0 64 64 32 |    8    8 |   64   64 |   OK     140 ms |"
      "      0.50 ms |   99.0 | results differ    |",
  };
  for (const std::string& line : lines) ParseTunerLine(line, names, best, "test");
  EXPECT_EQ(names, (std::vector<std::string>{"GEMMK", "MWG", "NWG", "KWG"}));
  EXPECT_EQ(best.configurations, 2);  // the row whose results differ does not count
  EXPECT_DOUBLE_EQ(best.gflops, 25.0);
  EXPECT_EQ(best.parameters,
            (std::map<std::string, size_t>{{"GEMMK", 0}, {"MWG", 32}, {"NWG", 32}, {"KWG", 32}}));
}

TEST(ClblastTuner, ShapeArgumentsNameTheShapeAndDevice) {
  const std::vector<std::string> args = silk::cl::tuner::ShapeArgs({2624, 768, 256}, 1, 0, 0.5);
  const std::vector<std::string> expected = {
      "-platform", "1",   "-device", "0",   "-precision", "32",       "-m",    "2624",
      "-n",        "768", "-k",      "256", "-fraction",  "0.500000", "-runs", "2"};
  EXPECT_EQ(args, expected);
}
