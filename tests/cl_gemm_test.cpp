// Both GEMM backends (lib/compute/gemm.h: CLBlast and silk's CPU-device kernels) against a double
// reference: every shape of a training step of the small and tiny presets (fewer windows, same
// widths), odd shapes that leave tails in every dimension, k long enough to be cut into chunks or
// split across items, alpha/beta, beta = 0 over NaN, strided views at unaligned offsets, and
// batches with gaps between them.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "lib/compute/gemm.h"
#include "lib/eval/speed_bench.h"
#include "lib/model/silk_model.h"
#include "tests/cl_harness.h"

namespace silk {
namespace {

using test::Rt;

struct GemmCase {
  std::string name;
  int64_t batch, m, n, k;
  bool ta, tb;
  float alpha = 1.0f, beta = 0.0f;
  int64_t pad = 0;  // extra columns of every stored operand (row stride = cols + pad) and
                    // extra rows between batches; with pad > 0 the operands start at offset 1
  int64_t row_step = 1;  // the reference checks every row_step-th row of C (big cases)
  int64_t shift = 0;     // every operand starts this many floats further into its buffer
};

// A stored operand: (batch,) rows x cols inside a larger buffer, row stride cols + pad, batch
// stride (rows + pad) * (cols + pad), first element at offset (pad > 0) + shift.
struct Stored {
  Tensor view;
  std::vector<float> host;  // the whole buffer
  int64_t offset, ld, batch_stride;
  float at(int64_t b, int64_t r, int64_t c) const {
    return host[static_cast<size_t>(offset + b * batch_stride + r * ld + c)];
  }
};

Stored MakeStored(int64_t batch, int64_t rows, int64_t cols, int64_t pad, int64_t shift,
                  bool batched,
                  uint32_t seed, float fill_value = 0.0f, bool fill = false) {
  Stored s;
  s.ld = cols + pad;
  s.batch_stride = (rows + pad) * s.ld;
  s.offset = (pad > 0 ? 1 : 0) + shift;
  const int64_t total = s.offset + batch * s.batch_stride;
  s.host = fill ? std::vector<float>(static_cast<size_t>(total), fill_value)
                : test::RandomVector(static_cast<size_t>(total), seed);
  Tensor buffer = test::UploadTensor({total}, s.host);
  Tensor t = buffer;
  t.offset = s.offset;
  if (batched) {
    t.rank = 3;
    t.shape = {batch, rows, cols, 0};
    t.strides = {s.batch_stride, s.ld, 1, 0};
  } else {
    t.rank = 2;
    t.shape = {rows, cols, 0, 0};
    t.strides = {s.ld, 1, 0, 0};
  }
  s.view = t;
  return s;
}

// Runs the case on `backend`; returns the relative error against the double reference and
// checks that nothing outside C's view changed and that a second run is bitwise the same.
double RunCase(const GemmCase& g, cl::GemmBackend backend) {
  Rt().set_gemm_backend(backend);
  const bool batched = g.batch > 1;
  const Stored a = g.ta ? MakeStored(g.batch, g.k, g.m, g.pad, g.shift, batched, 1)
                        : MakeStored(g.batch, g.m, g.k, g.pad, g.shift, batched, 1);
  const Stored b = g.tb ? MakeStored(g.batch, g.n, g.k, g.pad, g.shift, batched, 2)
                        : MakeStored(g.batch, g.k, g.n, g.pad, g.shift, batched, 2);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const Stored c = g.beta == 0.0f ? MakeStored(g.batch, g.m, g.n, g.pad, g.shift, batched, 3, nan, true)
                                  : MakeStored(g.batch, g.m, g.n, g.pad, g.shift, batched, 3);
  const Transpose ta = g.ta ? Transpose::kYes : Transpose::kNo;
  const Transpose tb = g.tb ? Transpose::kYes : Transpose::kNo;
  auto run = [&] {
    if (batched)
      GemmBatched(Rt(), ta, tb, g.alpha, a.view, b.view, g.beta, c.view);
    else
      Gemm(Rt(), ta, tb, g.alpha, a.view, b.view, g.beta, c.view);
  };
  run();
  Tensor whole = c.view;
  whole.offset = 0, whole.rank = 1;
  whole.shape = {static_cast<int64_t>(c.host.size()), 0, 0, 0};
  whole.strides = {1, 0, 0, 0};
  const std::vector<float> got_all = Download(Rt(), whole);

  std::vector<double> want, got;
  std::vector<bool> inside(c.host.size(), false);
  for (int64_t bi = 0; bi < g.batch; ++bi) {
    for (int64_t i = 0; i < g.m; ++i) {
      for (int64_t j = 0; j < g.n; ++j) {
        const size_t at = static_cast<size_t>(c.offset + bi * c.batch_stride + i * c.ld + j);
        inside[at] = true;
        if (i % g.row_step != 0) continue;
        double sum = 0.0;
        for (int64_t p = 0; p < g.k; ++p) {
          const double av = g.ta ? a.at(bi, p, i) : a.at(bi, i, p);
          const double bv = g.tb ? b.at(bi, j, p) : b.at(bi, p, j);
          sum += av * bv;
        }
        want.push_back(g.alpha * sum + (g.beta == 0.0f ? 0.0 : g.beta * c.host[at]));
        got.push_back(got_all[at]);
      }
    }
  }
  int changed_outside = 0;
  for (size_t i = 0; i < c.host.size(); ++i) {
    if (inside[i]) continue;
    const bool same = std::isnan(c.host[i]) ? std::isnan(got_all[i]) : got_all[i] == c.host[i];
    if (!same) ++changed_outside;
  }
  EXPECT_EQ(changed_outside, 0) << g.name << " wrote outside C's view";
  if (g.beta == 0.0f) {  // C is all NaN before, so a second run sees the same input
    run();
    EXPECT_TRUE(test::BitwiseEqual(Download(Rt(), whole), got_all)) << g.name << " not repeatable";
  }
  return test::RelativeError(got, want);
}

void ExpectBothBackends(const std::vector<GemmCase>& cases, double tolerance) {
  const cl::GemmBackend previous = Rt().gemm_backend();
  for (const cl::GemmBackend backend : {cl::GemmBackend::kCpu, cl::GemmBackend::kClblast}) {
    double worst = 0.0;
    std::string worst_name;
    for (const GemmCase& g : cases) {
      const double error = RunCase(g, backend);
      EXPECT_LE(error, tolerance) << g.name << " on " << cl::GemmBackendName(backend);
      if (error >= worst) worst = error, worst_name = g.name;
    }
    test::Report(std::string(cl::GemmBackendName(backend)) + ": worst of " +
                     std::to_string(cases.size()) + " (" + worst_name + ")",
                 worst);
  }
  Rt().set_gemm_backend(previous);
}

std::vector<GemmCase> ModelCases(const std::string& preset, int64_t windows) {
  const ModelConfig config = BenchModelConfig(preset, 22);
  std::vector<GemmCase> cases;
  for (const GemmMeasurement& g : StepGemms(config, windows, 41))
    cases.push_back({preset + " " + g.name, g.batch, g.m, g.n, g.k, g.transpose_a, g.transpose_b});
  return cases;
}

TEST(GemmBackends, EveryShapeOfTheSmallAndTinyTrainingSteps) {
  std::vector<GemmCase> cases = ModelCases("small", 2);
  for (const GemmCase& g : ModelCases("tiny", 3)) cases.push_back(g);
  ExpectBothBackends(cases, 1e-5);
}

TEST(GemmBackends, OddShapesTransposesAlphaBetaAndViews) {
  std::vector<GemmCase> cases;
  const int64_t shapes[][3] = {{1, 1, 1},    {1, 37, 5},    {13, 1, 7},
                               {13, 7, 1},   {12, 32, 16},  {25, 33, 17},
                               {37, 65, 31}, {97, 131, 67}, {11, 95, 300},
                               // 512 rows or more: a row-major A's ld is compiled in (A_LD)
                               {517, 45, 33}, {601, 70, 300}};
  for (const auto& s : shapes) {
    for (int t = 0; t < 4; ++t) {
      const bool ta = t & 1, tb = t & 2;
      const std::string name = std::to_string(s[0]) + "x" + std::to_string(s[1]) + "x" +
                               std::to_string(s[2]) + (ta ? " ta" : "") + (tb ? " tb" : "");
      cases.push_back({name, 1, s[0], s[1], s[2], ta, tb});
      cases.push_back({name + " alpha beta views", 1, s[0], s[1], s[2], ta, tb, 0.5f, -0.75f, 3});
    }
  }
  ExpectBothBackends(cases, 1e-5);
}

TEST(GemmBackends, LongKChunkedAndSplit) {
  // k > 512 is cut into chunks (accumulated with beta 1); few blocks and k >= 2048 split k across
  // items (the relative-position table's gradient is 81 x 32 x batch*heads*T).
  std::vector<GemmCase> cases = {
      {"chunked 40x70x1100", 1, 40, 70, 1100, false, true},
      {"chunked 200x64x2049 tn beta", 1, 200, 64, 2049, true, false, 1.0f, 1.0f},
      {"split 81x32x5000 tn", 1, 81, 32, 5000, true, false},
      {"split 81x32x4097 tn alpha beta views", 1, 81, 32, 4097, true, false, 2.0f, 0.5f, 2},
      {"split 5x3x3000 nn", 1, 5, 3, 3000, false, false},
      {"split 7x40x2600 nt", 1, 7, 40, 2600, false, true, 1.0f, -1.0f, 1},
      {"chunked 530x40x1100 nn alpha beta views", 1, 530, 40, 1100, false, false, 0.5f, 1.0f, 5},
  };
  ExpectBothBackends(cases, 1e-5);
}

TEST(GemmBackends, TiledSweepsAndOnePassC) {
  // A swept operand beyond 1 MB per chunk goes in tiles (the last one narrower); a C of 2^21
  // floats or more with op(A) not transposed is written in one pass over k (lib/compute/gemm_cpu.cpp).
  // Every 5th (7th) row against the reference: each 12-row block still has checked rows.
  std::vector<GemmCase> cases = {
      {"tiled panels 700x600x1024 nt", 1, 700, 600, 1024, false, true, 1.0f, 0.0f, 0, 5},
      {"tiled blocks 530x610x1024 tn alpha beta views", 1, 530, 610, 1024, true, false, 0.5f,
       -0.75f, 3, 5},
      {"one pass, tiled 2053x1022x520 nn beta", 1, 2053, 1022, 520, false, false, 1.0f, 1.0f, 0,
       7},
  };
  ExpectBothBackends(cases, 1e-5);
}

TEST(GemmBackends, BatchesWithGapsAndOddSizes) {
  std::vector<GemmCase> cases;
  for (int t = 0; t < 4; ++t) {
    const bool ta = t & 1, tb = t & 2;
    const std::string suffix = std::string(ta ? " ta" : "") + (tb ? " tb" : "");
    cases.push_back({"batched 9x(41x41x32)" + suffix, 9, 41, 41, 32, ta, tb});
    // CLBlast's indirect kernel (64^3 and up on PoCL's tuning) from an unaligned offset
    cases.push_back({"batched 2x(64x64x64) gaps" + suffix, 2, 64, 64, 64, ta, tb, 1.0f, 0.0f, 1});
    cases.push_back({"batched 5x(7x13x5) gaps" + suffix, 5, 7, 13, 5, ta, tb, 1.5f, 0.25f, 2});
    cases.push_back({"batched 3x(29x47x600) gaps" + suffix, 3, 29, 47, 600, ta, tb, 1.0f, 0.0f, 1});
    // 13 x 41 = 533 rows in all: the compiled-ld kernel, per batch
    cases.push_back({"batched 13x(41x33x41) gaps" + suffix, 13, 41, 33, 41, ta, tb, 1.0f, 0.5f, 3});
  }
  ExpectBothBackends(cases, 1e-5);
}

// Batched operands stored contiguously (ld = columns, no gaps) at nonzero offsets, aligned for
// a sub-buffer (64 floats) or not (7): what attention's per-head products pass, at sizes where
// CLBlast takes its indirect kernel (64^3 and up on PoCL's tuning), which reads no copy of such
// operands and got every product wrong from a nonzero offset.
TEST(GemmBackends, BatchedContiguousOperandsAtOffsets) {
  std::vector<GemmCase> cases;
  for (const int64_t shift : {int64_t{0}, int64_t{64}, int64_t{7}}) {
    for (int t = 0; t < 4; ++t) {
      const bool ta = t & 1, tb = t & 2;
      const std::string name = "batched 3x(64x128x64) at offset " + std::to_string(shift) +
                               (ta ? " ta" : "") + (tb ? " tb" : "");
      cases.push_back({name, 3, 64, 128, 64, ta, tb, 1.0f, 0.0f, 0, 1, shift});
    }
  }
  ExpectBothBackends(cases, 1e-5);
}

TEST(GemmBackends, ChoiceByNameEnvironmentAndDeviceType) {
  const cl::DeviceInfo& device = Rt().device();
  EXPECT_EQ(cl::ResolveGemmBackend(device, "cpu"), cl::GemmBackend::kCpu);
  EXPECT_EQ(cl::ResolveGemmBackend(device, "clblast"), cl::GemmBackend::kClblast);
  EXPECT_THROW(cl::ResolveGemmBackend(device, "eigen"), Error);
  EXPECT_STREQ(cl::GemmBackendName(cl::GemmBackend::kCpu), "cpu");
  EXPECT_STREQ(cl::GemmBackendName(cl::GemmBackend::kClblast), "clblast");
  // auto without a tuning cache entry: by device type (PoCL's device is a CPU).
  cl::DeviceInfo cpu = device, gpu = device;
  cpu.type = "CPU", gpu.type = "GPU";
  const std::string none = test::TmpDir() + "/no-such-tuning-file.json";
  setenv("SILK_TUNING_FILE", none.c_str(), 1);
  gpu.platform_name = "Some GPU platform";  // no shipped entry matches it
  EXPECT_EQ(cl::ResolveGemmBackend(cpu, "auto"), cl::GemmBackend::kCpu);
  EXPECT_EQ(cl::ResolveGemmBackend(gpu, "auto"), cl::GemmBackend::kClblast);
  // A tuning cache entry for the device records what `silk tune` measured; auto follows it.
  const std::string cache = test::TmpDir() + "/gemm-choice-tuning.json";
  {
    std::ofstream out(cache);
    out << R"({"format": "silk-clblast-tuning", "version": 1, "entries": [{"name": "t",
      "device": ")"
        << device.device_name << R"(", "precision": 32,
      "kernels": {"GemmRoutine": {"XGEMM_MIN_INDIRECT_SIZE": 64}}, "gemm": "clblast"}]})";
  }
  setenv("SILK_TUNING_FILE", cache.c_str(), 1);
  EXPECT_EQ(cl::ResolveGemmBackend(cpu, "auto"), cl::GemmBackend::kClblast);
  EXPECT_EQ(cl::ResolveGemmBackend(cpu, "cpu"), cl::GemmBackend::kCpu);  // a name wins
  unsetenv("SILK_TUNING_FILE");
}

TEST(GemmBackends, FrozenWeightsArePackedOnceAndGiveTheSameProducts) {
  const cl::GemmBackend previous = Rt().gemm_backend();
  Rt().set_gemm_backend(cl::GemmBackend::kCpu);
  std::vector<float> hx, hw;
  const Tensor x = test::RandomTensor({41, 404}, 31, &hx);
  const Tensor w = test::RandomTensor({202, 404}, 32, &hw);  // n = 202: a tail panel
  const Tensor y = MakeTensor(Rt(), {41, 202});
  GemmWeights(Rt(), x, w, y);
  const std::vector<float> unfrozen = Download(Rt(), y);
  const std::vector<double> want =
      test::MatMulTransB(test::ToDouble(hx), test::ToDouble(hw), 41, 404, 202);
  test::Report("GemmWeights 41x202x404", test::RelativeError(unfrozen, want));
  EXPECT_LE(test::RelativeError(unfrozen, want), 1e-5);
  EXPECT_TRUE(Rt().packed_weights().empty());  // not frozen: nothing kept

  Rt().set_weights_frozen(true);
  GemmWeights(Rt(), x, w, y);
  const size_t kept = Rt().packed_weights().size();
  EXPECT_EQ(kept, 2u);  // the packed copy and the retained source
  EXPECT_TRUE(test::BitwiseEqual(Download(Rt(), y), unfrozen));
  GemmWeights(Rt(), x, w, y);  // reused, not packed again
  EXPECT_EQ(Rt().packed_weights().size(), kept);
  EXPECT_TRUE(test::BitwiseEqual(Download(Rt(), y), unfrozen));
  // Another weight (a view at an offset of the same buffer) gets its own entry.
  GemmWeights(Rt(), x, w.Slice(0, 2, 100), y.Slice(1, 0, 100));
  EXPECT_EQ(Rt().packed_weights().size(), kept + 2);
  Rt().set_weights_frozen(false);
  EXPECT_TRUE(Rt().packed_weights().empty());
  Rt().set_gemm_backend(previous);
}

}  // namespace
}  // namespace silk
