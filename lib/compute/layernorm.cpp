#include "lib/compute/layernorm.h"

#include <string>

#include "lib/compute/elementwise.h"

namespace silk {

namespace {

constexpr const char* kFile = "layernorm.cl";

// Rows per block of the first pass of the gain/bias gradient (a column reduction): fewer on a
// GPU, whose items take one column each and want more of them in flight.
constexpr int kRowsPerBlock = 64;
constexpr int kRowsPerBlockGpu = 16;

void CheckShapes(const Tensor& x, const Tensor& gain, const Tensor& mean, const Tensor& rstd,
                 const Tensor& like, const char* op) {
  RequireContiguous(x, op, "x");
  RequireContiguous(gain, op, "gain");
  RequireContiguous(mean, op, "mean");
  RequireContiguous(rstd, op, "rstd");
  RequireContiguous(like, op, "output");
  if (gain.numel() != x.cols() || mean.numel() != x.rows() || rstd.numel() != x.rows() ||
      like.numel() != x.numel()) {
    throw Error(std::string(op) + ": x " + x.ShapeString() + ", gain " + gain.ShapeString() +
                ", mean " + mean.ShapeString() + ", rstd " + rstd.ShapeString() + " do not agree");
  }
}

}  // namespace

void LayerNormForward(const cl::Runtime& rt, const Tensor& x, const Tensor& gain,
                      const Tensor& bias, const Tensor& y, const Tensor& mean, const Tensor& rstd,
                      RowLayout layout) {
  CheckShapes(x, gain, mean, rstd, y, "LayerNormForward");
  RequireSameSize(gain, bias, "LayerNormForward (gain vs bias)");
  const int rows = static_cast<int>(x.rows()), cols = static_cast<int>(x.cols());
  LaunchRowKernel(rt, layout, kFile, "", "layernorm_forward", rows, cols, x.buffer, x.offset_arg(),
                  gain.buffer, gain.offset_arg(), bias.buffer, bias.offset_arg(), y.buffer,
                  y.offset_arg(), mean.buffer, mean.offset_arg(), rstd.buffer, rstd.offset_arg(),
                  rows, cols);
}

void BiasResidualLayerNormForward(const cl::Runtime& rt, const Tensor& h, const Tensor& lin_bias,
                                  const Tensor* residual, const Tensor& gain, const Tensor& bias,
                                  const Tensor& y, const Tensor& mean, const Tensor& rstd,
                                  RowLayout layout) {
  const char* op = "BiasResidualLayerNormForward";
  CheckShapes(h, gain, mean, rstd, y, op);
  RequireSameSize(gain, bias, "BiasResidualLayerNormForward (gain vs bias)");
  RequireContiguous(lin_bias, op, "lin_bias");
  RequireSameSize(gain, lin_bias, "BiasResidualLayerNormForward (gain vs lin_bias)");
  if (residual) {
    RequireContiguous(*residual, op, "residual");
    RequireSameSize(*residual, h, "BiasResidualLayerNormForward (residual vs h)");
  }
  // Without a residual, h itself stands in for the unused argument.
  const Tensor& res = residual ? *residual : h;
  const int rows = static_cast<int>(h.rows()), cols = static_cast<int>(h.cols());
  LaunchRowKernel(rt, layout, kFile, "", "bias_residual_layernorm_forward", rows, cols, h.buffer,
                  h.offset_arg(), lin_bias.buffer, lin_bias.offset_arg(), res.buffer,
                  res.offset_arg(), static_cast<int>(residual != nullptr), gain.buffer,
                  gain.offset_arg(), bias.buffer, bias.offset_arg(), y.buffer, y.offset_arg(),
                  mean.buffer, mean.offset_arg(), rstd.buffer, rstd.offset_arg(), rows, cols);
}

void LayerNormBackward(const cl::Runtime& rt, const Tensor& x, const Tensor& gain,
                       const Tensor& mean, const Tensor& rstd, const Tensor& dy, const Tensor* dx,
                       const Tensor& dgain, const Tensor& dbias, bool accumulate,
                       RowLayout layout) {
  CheckShapes(x, gain, mean, rstd, dy, "LayerNormBackward");
  RequireContiguous(dgain, "LayerNormBackward", "dgain");
  RequireContiguous(dbias, "LayerNormBackward", "dbias");
  RequireSameSize(gain, dgain, "LayerNormBackward (gain vs dgain)");
  RequireSameSize(gain, dbias, "LayerNormBackward (gain vs dbias)");
  const int rows = static_cast<int>(x.rows()), cols = static_cast<int>(x.cols());
  if (dx) {
    RequireContiguous(*dx, "LayerNormBackward", "dx");
    RequireSameSize(*dx, x, "LayerNormBackward (dx vs x)");
  }
  const bool group = ResolveRowLayout(rt, layout) == RowLayout::kGroupPerRow;
  const int rows_per_block = group ? kRowsPerBlockGpu : kRowsPerBlock;
  const int blocks = (rows + rows_per_block - 1) / rows_per_block;
  const cl::Buffer partial = rt.Scratch(2 * static_cast<size_t>(blocks) * cols * sizeof(float));
  cl::Kernel final_sum = rt.GetKernel(kFile, "layernorm_backward_params_final");
  final_sum.SetArgs(partial, dgain.buffer, dgain.offset_arg(), dbias.buffer, dbias.offset_arg(),
                    cols, blocks, static_cast<int>(accumulate));
  if (!group) {
    // One pass: each item a block of rows, input gradient and partial sums together.
    cl::Kernel k = rt.GetKernel(kFile, "layernorm_backward_rows");
    const Tensor& out = dx ? *dx : dy;  // not written without dx
    k.SetArgs(x.buffer, x.offset_arg(), gain.buffer, gain.offset_arg(), mean.buffer,
              mean.offset_arg(), rstd.buffer, rstd.offset_arg(), dy.buffer, dy.offset_arg(),
              out.buffer, out.offset_arg(), rows, cols, static_cast<int>(accumulate),
              static_cast<int>(dx != nullptr), partial, rows_per_block, blocks);
    rt.LaunchGroups(k, static_cast<size_t>(blocks), 1);
    rt.Launch1D(final_sum, cols);
    return;
  }
  if (dx) {
    LaunchRowKernel(rt, layout, kFile, "", "layernorm_backward_input", rows, cols, x.buffer,
                    x.offset_arg(), gain.buffer, gain.offset_arg(), mean.buffer, mean.offset_arg(),
                    rstd.buffer, rstd.offset_arg(), dy.buffer, dy.offset_arg(), dx->buffer,
                    dx->offset_arg(), rows, cols, static_cast<int>(accumulate));
  }
  // dgain, dbias: partial column sums per block of rows, then the blocks added in order.
  cl::Kernel k = rt.GetKernel(kFile, "layernorm_backward_params_partial_group");
  k.SetArgs(x.buffer, x.offset_arg(), mean.buffer, mean.offset_arg(), rstd.buffer,
            rstd.offset_arg(), dy.buffer, dy.offset_arg(), partial, rows, cols, rows_per_block,
            blocks);
  rt.Launch2D(k, cols, blocks);
  rt.Launch1D(final_sum, cols);
}

}  // namespace silk
