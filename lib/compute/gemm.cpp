#include "lib/compute/gemm.h"

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "lib/compute/clblast_tuning.h"
#include "lib/compute/gemm_internal.h"
#include "lib/util/cache_folder.h"

namespace silk {

namespace gemm_internal {

std::string GemmCall::Shapes() const {
  return std::string(batched ? "GemmBatched" : "Gemm") + " (a " + a.ShapeString() +
         (ta == Transpose::kYes ? "^T" : "") + ", b " + b.ShapeString() +
         (tb == Transpose::kYes ? "^T" : "") + ", c " + c.ShapeString() + ")";
}

}  // namespace gemm_internal

namespace {

using gemm_internal::GemmCall;
using gemm_internal::Operand;

Operand Describe(const Tensor& t, int rank, const char* name, const char* routine) {
  if (t.rank != rank || t.strides[rank - 1] != 1 ||
      (t.shape[rank - 2] > 1 && t.strides[rank - 2] < t.shape[rank - 1])) {
    throw Error(std::string(routine) + ": operand " + name + " " + t.ShapeString() + " must be " +
                std::to_string(rank) + "-D with unit column stride");
  }
  const int64_t ld = std::max(t.strides[rank - 2], t.shape[rank - 1]);
  return {t.shape[rank - 2], t.shape[rank - 1], ld, rank == 3 ? t.strides[0] : 0};
}

// Returns whether `epilogue` was applied (the CPU backend only).
bool Run(const cl::Runtime& rt, Transpose ta, Transpose tb, float alpha, const Tensor& a,
         const Tensor& b, float beta, const Tensor& c, bool batched, bool b_is_weight = false,
         const gemm_internal::Epilogue& epilogue = {}) {
  const char* routine = batched ? "GemmBatched" : "Gemm";
  const int rank = batched ? 3 : 2;
  const Operand oa = Describe(a, rank, "a", routine);
  const Operand ob = Describe(b, rank, "b", routine);
  const Operand oc = Describe(c, rank, "c", routine);
  const int64_t m = ta == Transpose::kYes ? oa.cols : oa.rows;
  const int64_t k = ta == Transpose::kYes ? oa.rows : oa.cols;
  const int64_t kb = tb == Transpose::kYes ? ob.cols : ob.rows;
  const int64_t n = tb == Transpose::kYes ? ob.rows : ob.cols;
  const int64_t batch = batched ? c.shape[0] : 1;
  const GemmCall call{ta, tb, alpha, beta, a, b, c, oa, ob, oc, m, n, k, batch, batched};
  if (k != kb || oc.rows != m || oc.cols != n ||
      (batched && (a.shape[0] != batch || b.shape[0] != batch))) {
    throw Error(call.Shapes() + ": shapes do not agree");
  }
  if (rt.gemm_backend() != cl::GemmBackend::kCpu) {
    ClblastGemm(rt, call);
    return false;
  }
  if (b_is_weight && rt.weights_frozen()) {
    // The key names the weight's memory; the entry retains the weight's buffer as well, so that
    // its cl_mem cannot be reused by another allocation while the key is in use.
    const std::string key = std::to_string(reinterpret_cast<uintptr_t>(b.buffer.get())) + ":" +
                            std::to_string(b.offset) + ":" + std::to_string(n) + "x" +
                            std::to_string(k) + ":" + std::to_string(ob.ld);
    auto& cache = rt.packed_weights();
    auto found = cache.find(key);
    if (found == cache.end()) {
      found = cache.emplace(key, CpuPackB(rt, call)).first;
      cache.emplace(key + ":source", b.buffer);
    }
    return CpuGemm(rt, call, &found->second, epilogue);
  }
  return CpuGemm(rt, call, nullptr, epilogue);
}

}  // namespace

void Gemm(const cl::Runtime& rt, Transpose transpose_a, Transpose transpose_b, float alpha,
          const Tensor& a, const Tensor& b, float beta, const Tensor& c) {
  Run(rt, transpose_a, transpose_b, alpha, a, b, beta, c, false);
}

void GemmBatched(const cl::Runtime& rt, Transpose transpose_a, Transpose transpose_b, float alpha,
                 const Tensor& a, const Tensor& b, float beta, const Tensor& c) {
  Run(rt, transpose_a, transpose_b, alpha, a, b, beta, c, true);
}

bool GemmWeights(const cl::Runtime& rt, const Tensor& x, const Tensor& weight, const Tensor& y,
                 const Tensor* bias, bool relu) {
  if (bias && (bias->numel() != y.cols() || !bias->contiguous()))
    throw Error("GemmWeights: bias " + bias->ShapeString() + " does not match y " +
                y.ShapeString());
  return Run(rt, Transpose::kNo, Transpose::kYes, 1.0f, x, weight, 0.0f, y, false, true,
             {bias, relu});
}

bool GemmWeightGradient(const cl::Runtime& rt, const Tensor& dy, const Tensor& x, float beta,
                        const Tensor& dweight, const Tensor* dbias) {
  if (beta != 0.0f && beta != 1.0f)
    throw Error("GemmWeightGradient: beta must be 0 or 1, not " + std::to_string(beta));
  gemm_internal::Epilogue sums;
  sums.a_sums = dbias;
  sums.accumulate_sums = beta == 1.0f;
  return Run(rt, Transpose::kYes, Transpose::kNo, 1.0f, dy, x, beta, dweight, false, false, sums) &&
         dbias;
}

bool GemmReluWeightGradient(const cl::Runtime& rt, const Tensor& dy, const Tensor& y,
                            const Tensor& d_pre, const Tensor& x, float beta, const Tensor& dweight,
                            const Tensor& dbias) {
  if (beta != 0.0f && beta != 1.0f)
    throw Error("GemmReluWeightGradient: beta must be 0 or 1, not " + std::to_string(beta));
  if (rt.gemm_backend() != cl::GemmBackend::kCpu) return false;
  gemm_internal::Epilogue extras;
  extras.a_sums = &dbias;
  extras.accumulate_sums = beta == 1.0f;
  extras.a_relu_output = &y;
  extras.a_masked = &d_pre;
  return Run(rt, Transpose::kYes, Transpose::kNo, 1.0f, dy, x, beta, dweight, false, false, extras);
}

namespace cl {

const char* GemmBackendName(GemmBackend backend) {
  return backend == GemmBackend::kCpu ? "cpu" : "clblast";
}

bool IsGemmBackendChoice(const std::string& choice) {
  return choice == "auto" || choice == "clblast" || choice == "cpu";
}

GemmBackend ResolveGemmBackend(const DeviceInfo& device, const std::string& choice) {
  std::string name = choice;
  if (name.empty()) name = EnvOrEmpty("SILK_GEMM");
  if (name == "cpu") return GemmBackend::kCpu;
  if (name == "clblast") return GemmBackend::kClblast;
  if (!name.empty() && !IsGemmBackendChoice(name))
    throw Error("unknown GEMM backend '" + name + "'" + (choice.empty() ? " in SILK_GEMM" : "") +
                " (expected auto, clblast or cpu)");
  // auto: what `silk tune` measured for this device, else by device type.
  const ClblastTuning tuning =
      FindClblastTuning(device.platform_name, device.device_name, device.version,
                        TuningCachePath(device.device_name));
  if (tuning.gemm_backend == "cpu") return GemmBackend::kCpu;
  if (tuning.gemm_backend == "clblast") return GemmBackend::kClblast;
  return device.type == "CPU" ? GemmBackend::kCpu : GemmBackend::kClblast;
}

}  // namespace cl

}  // namespace silk
