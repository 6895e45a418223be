#include "lib/compute/loss.h"

#include "lib/compute/elementwise.h"

namespace silk {

namespace {

void CheckLossArgs(const char* op, const Tensor& pred, const Tensor& target, const Tensor* weight,
                   float normaliser) {
  RequireContiguous(pred, op, "pred");
  RequireContiguous(target, op, "target");
  RequireSameSize(pred, target, op);
  if (weight) {
    RequireContiguous(*weight, op, "weight");
    RequireSameSize(pred, *weight, op);
  }
  if (!(normaliser > 0.0f)) throw Error(std::string(op) + ": the normaliser must be > 0");
}

}  // namespace

void L1LossForward(const cl::Runtime& rt, const Tensor& pred, const Tensor& target,
                   const Tensor* weight, float normaliser, const Tensor& loss) {
  CheckLossArgs("L1LossForward", pred, target, weight, normaliser);
  RequireContiguous(loss, "L1LossForward", "loss");
  if (loss.numel() != 1) throw Error("L1LossForward: loss must have one element");
  const Tensor& w = weight ? *weight : pred;  // a valid buffer when there are no weights
  // Two passes (cl_kernels/loss.cl): kLossGroups partial sums in the scratch buffer, then their
  // sum.
  constexpr int kLossGroups = 64;
  cl::Kernel partial = rt.GetKernel("loss.cl", "l1_forward_partial");
  const size_t local = rt.ReductionLocalSize(partial, 256);
  const int n = static_cast<int>(pred.numel());
  const cl::Buffer partials = rt.Scratch(kLossGroups * sizeof(float));
  partial.SetArgs(pred.buffer, pred.offset_arg(), target.buffer, target.offset_arg(), w.buffer,
                  w.offset_arg(), static_cast<int>(weight != nullptr), n, partials,
                  cl::LocalBytes{local * sizeof(float)});
  rt.LaunchGroups(partial, kLossGroups, local);
  cl::Kernel final_sum = rt.GetKernel("loss.cl", "l1_forward_final");
  const size_t final_local = rt.ReductionLocalSize(final_sum, kLossGroups);
  final_sum.SetArgs(partials, kLossGroups, 1.0f / normaliser, loss.buffer, loss.offset_arg(),
                    cl::LocalBytes{final_local * sizeof(float)});
  rt.LaunchGroups(final_sum, 1, final_local);
}

float L1LossValue(const cl::Runtime& rt, const Tensor& pred, const Tensor& target,
                  const Tensor* weight, float normaliser, const Tensor& loss) {
  L1LossForward(rt, pred, target, weight, normaliser, loss);
  return Download(rt, loss)[0];
}

void L1LossBackward(const cl::Runtime& rt, const Tensor& pred, const Tensor& target,
                    const Tensor* weight, float normaliser, const Tensor& dpred, float dloss) {
  CheckLossArgs("L1LossBackward", pred, target, weight, normaliser);
  RequireContiguous(dpred, "L1LossBackward", "dpred");
  RequireSameSize(pred, dpred, "L1LossBackward");
  const Tensor& w = weight ? *weight : pred;
  cl::Kernel k = rt.GetKernel("loss.cl", "l1_backward");
  const int n = static_cast<int>(pred.numel());
  k.SetArgs(pred.buffer, pred.offset_arg(), target.buffer, target.offset_arg(), w.buffer,
            w.offset_arg(), static_cast<int>(weight != nullptr), n, dloss / normaliser,
            dpred.buffer, dpred.offset_arg());
  rt.Launch1D(k, n);
}

}  // namespace silk
