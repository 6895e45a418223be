// silk bench end to end through a bash pipe: the JSON has every measurement, and the figures are
// consistent with each other (no timing thresholds: this machine is shared).

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "lib/eval/speed_bench.h"
#include "lib/model/model_file.h"
#include "tests/cli_harness.h"

namespace {

const std::string kStderr = std::string(SILK_TEST_TMP) + "/cli_bench_stderr.txt";

using Result = silk::test::ShellResult;

// Runs `silk bench ARGS` through bash; stdout through the pipe, stderr through a file.
Result RunBench(const std::string& arguments) {
  return silk::test::RunShell("$SILK bench " + arguments, kStderr);
}

TEST(CliBench, TinyJsonHasEveryMeasurement) {
  const Result r = RunBench("--preset tiny --repeats 1 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);  // throws (fails) if not JSON
  EXPECT_EQ(j.at("preset"), "tiny");
  EXPECT_EQ(j.at("batch"), 64);
  EXPECT_EQ(j.at("frames"), 41);
  EXPECT_EQ(j.at("config").at("d_model"), 64);
  // The shipped model's widths, from the layout functions and from the model file itself.
  const silk::DataOptions shipped = silk::ShippedDataOptions();
  EXPECT_EQ(j.at("config").at("d_in"), silk::InputFeatureCount(22, shipped));
  EXPECT_EQ(j.at("config").at("d_out"), silk::OutputFeatureCount(22, shipped));
  const silk::ModelFile model =
      silk::LoadModelFile(std::string(SILK_SOURCE_DIR) + "/models/silk-small-lafan1.safetensors");
  EXPECT_EQ(j.at("config").at("d_in"), model.meta.config.d_in);
  EXPECT_EQ(j.at("config").at("d_out"), model.meta.config.d_out);
  EXPECT_EQ(j.at("statistic"), "median");
  EXPECT_EQ(j.at("dropout"), 0.0);

  // Every GEMM of a training step (6 Linear layers x forward, dx (not for the input layer), dW;
  // 9 attention products), each timed with both backends.
  const auto& gemms = j.at("gemm");
  ASSERT_EQ(gemms.size(), 6u * 3 - 1 + 9);
  EXPECT_EQ(gemms[0].at("name"), "input");
  EXPECT_EQ(gemms[2].at("name"), "qkv");
  EXPECT_EQ(gemms[2].at("op"), "NT");
  EXPECT_EQ(gemms[2].at("m"), 64 * 41);
  EXPECT_EQ(gemms[2].at("n"), 3 * 64);
  EXPECT_EQ(gemms[2].at("k"), 64);
  EXPECT_EQ(gemms[2].at("per_step"), 2);  // layers
  EXPECT_EQ(gemms[4].at("name"), "qkv.dw");
  EXPECT_EQ(gemms[4].at("op"), "TN");
  EXPECT_EQ(gemms[4].at("k"), 64 * 41);
  EXPECT_EQ(gemms[17].at("name"), "attention_qk");
  EXPECT_EQ(gemms[17].at("batch"), 64 * 4);  // batch x heads
  for (const auto& g : gemms) {
    const double flops = 2.0 * g.at("batch").get<double>() * g.at("m").get<double>() *
                         g.at("n").get<double>() * g.at("k").get<double>();
    for (const char* backend : {"cpu", "clblast"}) {
      const double seconds = g.at("seconds").at(backend), gflops = g.at("gflops").at(backend);
      ASSERT_GT(seconds, 0.0) << g.dump();
      EXPECT_NEAR(gflops, flops / seconds * 1e-9, 1e-6 * gflops) << g.dump();
    }
  }
  EXPECT_EQ(j.at("gemm_backend"), "cpu");  // auto on PoCL's CPU device

  const double forward = j.at("forward_seconds"), train = j.at("train_step_seconds");
  const double fill_1 = j.at("fill_1_seconds"), fill_batch = j.at("fill_batch_seconds");
  EXPECT_GT(forward, 0.0);
  EXPECT_GT(train, 0.0);
  EXPECT_GT(fill_1, 0.0);
  EXPECT_GT(fill_batch, 0.0);
  EXPECT_EQ(j.at("fill_batch_windows"), 64);
  // The minimum of the same repeats (what bench/compare sets against PyTorch's minimum).
  for (const char* name : {"forward", "train_step", "fill_1", "fill_batch"}) {
    const double median = j.at(std::string(name) + "_seconds");
    const double minimum = j.at(std::string(name) + "_min_seconds");
    EXPECT_GT(minimum, 0.0) << name;
    EXPECT_LE(minimum, median) << name;
  }
  EXPECT_NEAR(j.at("train_samples_per_second").get<double>(), 64 / train, 1e-6 * (64 / train));
  // The step's GEMM work set against the FMA peak measured in the same run.
  const double peak = j.at("fma_peak_gflops"), gflop = j.at("train_step_gemm_gflop");
  EXPECT_GT(peak, 0.0);
  // Forward x 3 for tiny at batch 64 x 41 (2624 rows, 4 heads of 16): per layer the projections
  // (3 + 1 + 2 x 4) 64 x 64 per row, q k^T and p v, q R^T over 81 offsets; input and output.
  const double per_layer = 2.0 * 2624 * 64 * 768 + 2.0 * 256 * 41 * 41 * 16 * 2 +
                           2.0 * 256 * 41 * 81 * 16;
  EXPECT_NEAR(gflop, 3 * (2 * per_layer + 2.0 * 2624 * (411 * 64 + 64 * 202)) * 1e-9, 1e-9);
  EXPECT_NEAR(j.at("train_step_peak_fraction").get<double>(), gflop / train / peak,
              1e-9 * gflop / train / peak);

  // Parameters as torch_reference.py counts them for tiny, at the shipped model's widths (d_in
  // 411, d_out 202 for J = 22): inp 411*64+64, relpos (16+16) + 1 + (16*16+16), per layer
  // 2*128 + 64*192+192 + 64*64+64 + 64*256+256 + 256*64+64, final norm 128, out 64*202+202.
  const int64_t d_in = j.at("config").at("d_in"), d_out = j.at("config").at("d_out");
  const int64_t params =
      d_in * 64 + 64 + 32 + 1 + 272 +
      2 * (256 + 64 * 192 + 192 + 64 * 64 + 64 + 64 * 256 + 256 + 256 * 64 + 64) + 128 +
      64 * d_out + d_out;
  EXPECT_EQ(j.at("params"), params);
  const auto& memory = j.at("memory");
  // Values, gradients and both Adam moments; the first two pad each of the 35 tensors to 64 floats.
  const int64_t state = memory.at("parameter_state_bytes");
  EXPECT_GE(state, params * 16);
  EXPECT_LT(state, (params + 35 * 64) * 16);
  EXPECT_GT(memory.at("arena_reserved_bytes").get<int64_t>(), 0);
  EXPECT_LE(memory.at("arena_high_water_bytes").get<int64_t>(),
            memory.at("arena_reserved_bytes").get<int64_t>());
  EXPECT_EQ(memory.at("peak_device_bytes").get<int64_t>(),
            memory.at("arena_reserved_bytes").get<int64_t>() + state +
                memory.at("io_bytes").get<int64_t>());
}

TEST(CliBench, OnlyRunsTheChosenSectionsAndTableIsDefault) {
  const Result r = RunBench("--preset tiny --repeats 1 --batch 2 --only fill");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("fill, 1 window"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("train step"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("GFLOP/s"), std::string::npos) << r.out;
}

// --dropout: the train section's step drops (silk train --dropout), and says so.
TEST(CliBench, DropoutTimesTheTrainingStepWithDropout) {
  Result r = RunBench("--preset tiny --repeats 1 --batch 2 --only train --json --dropout 0.1");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j.at("dropout"), 0.1);
  EXPECT_GT(j.at("train_step_seconds").get<double>(), 0.0);
  r = RunBench("--preset tiny --repeats 1 --batch 2 --only train --dropout 0.1");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("training with dropout 0.1"), std::string::npos) << r.out;
}

TEST(CliBench, BadOptionsFailWithOneLine) {
  Result r = RunBench("--preset huge --json");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(r.out.empty());
  EXPECT_NE(r.err.find("unknown preset 'huge'"), std::string::npos) << r.err;
  r = RunBench("--preset tiny --dropout 1");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err, "silk bench: error: --dropout is a probability: 0 <= p < 1, not 1\n") << r.err;
  r = RunBench("--preset tiny --only warp");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err,
            "silk bench: error: unknown section 'warp' (expected gemm, forward, train, fill)\n")
      << r.err;
  r = RunBench("--preset tiny --gemm eigen");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(r.out.empty());
  EXPECT_EQ(r.err, "silk bench: error: --gemm 'eigen': expected auto, clblast or cpu\n") << r.err;
  r = RunBench("--preset tiny --only gemm --gemm-backends cpu,blas");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("unknown GEMM backend 'blas'"), std::string::npos) << r.err;
  r = silk::test::RunShell("SILK_GEMM=fast $SILK bench --preset tiny --only fill", kStderr);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("unknown GEMM backend 'fast' in SILK_GEMM"), std::string::npos) << r.err;
}

TEST(CliBench, GemmOptionChoosesTheModelsBackend) {
  for (const char* backend : {"cpu", "clblast"}) {
    const Result r = RunBench(std::string("--preset tiny --repeats 1 --batch 2 --only fill --json "
                                          "--gemm ") +
                              backend);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_EQ(nlohmann::json::parse(r.out).at("gemm_backend"), backend);
  }
}

}  // namespace
