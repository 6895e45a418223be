#include "lib/compute/linear.h"

#include "lib/compute/elementwise.h"
#include "lib/compute/gemm.h"

namespace silk {

namespace {

// Rows per block of ColumnSum's first pass.
constexpr int kRowsPerBlock = 64;

Tensor AsMatrix(const Tensor& t, const char* op, const char* name) {
  RequireContiguous(t, op, name);
  return t.Reshape({t.rows(), t.cols()});
}

void CheckLinearShapes(const Tensor& x, const Tensor& weight, const Tensor& out_like,
                       const char* op, const char* out_name) {
  if (weight.rank != 2)
    throw Error(std::string(op) + ": weight must be (out, in), not " + weight.ShapeString());
  if (x.cols() != weight.dim(1) || out_like.cols() != weight.dim(0) ||
      x.rows() != out_like.rows()) {
    throw Error(std::string(op) + ": x " + x.ShapeString() + ", weight " + weight.ShapeString() +
                " and " + out_name + " " + out_like.ShapeString() + " do not agree");
  }
}

// A bias (cols) for the matrix y (rows, cols).
void CheckBias(const Tensor& y, const Tensor& bias, const char* op) {
  RequireContiguous(bias, op, "bias");
  if (bias.numel() != y.cols())
    throw Error(std::string(op) + ": bias " + bias.ShapeString() + " does not match " +
                y.ShapeString());
}

// y (rows, cols) += bias, then ReLU when asked: one pass (the kernel bias_add).
void LaunchBiasAdd(const cl::Runtime& rt, const Tensor& y, const Tensor& bias, bool relu) {
  cl::Kernel k = rt.GetKernel("linear.cl", "bias_add");
  const int rows = static_cast<int>(y.rows()), cols = static_cast<int>(y.cols());
  k.SetArgs(y.buffer, y.offset_arg(), bias.buffer, bias.offset_arg(), rows, cols,
            static_cast<int>(relu));
  rt.Launch1D(k, rows);
}

// Pass 2 of a column sum: db (+)= the block partials, added in block order.
void FinishColumnSum(const cl::Runtime& rt, const cl::Buffer& partial, const Tensor& db, int cols,
                     int blocks, bool accumulate) {
  cl::Kernel final_sum = rt.GetKernel("linear.cl", "column_sum_final");
  final_sum.SetArgs(partial, db.buffer, db.offset_arg(), cols, blocks,
                    static_cast<int>(accumulate));
  rt.Launch1D(final_sum, cols);
}

// dx (N, in) (+)= dy (N, out) W (out, in), when dx is asked for.
void InputGradient(const cl::Runtime& rt, const Tensor& x, const Tensor& weight,
                   const Tensor& dy2, const Tensor* dx, bool accumulate) {
  if (!dx) return;
  RequireSameSize(*dx, x, "LinearBackward (dx vs x)");
  Gemm(rt, Transpose::kNo, Transpose::kNo, 1.0f, dy2, weight, accumulate ? 1.0f : 0.0f,
       AsMatrix(*dx, "LinearBackward", "dx"));
}

// dx = dy W and dW (+)= dy^T x: the two GEMMs of every Linear backward. With `dbias`, also
// db (+)= the column sums of dy: by the weight gradient's GEMM where the backend can (as it
// packs dy^T), else by ColumnSum.
void LinearBackwardGemms(const cl::Runtime& rt, const Tensor& x, const Tensor& weight,
                         const Tensor& dy2, const Tensor* dx, const Tensor& dweight,
                         const Tensor* dbias, bool accumulate) {
  const float beta = accumulate ? 1.0f : 0.0f;
  InputGradient(rt, x, weight, dy2, dx, accumulate);
  // dW (out, in) = dy^T (out, N) x (N, in)
  if (!GemmWeightGradient(rt, dy2, AsMatrix(x, "LinearBackward", "x"), beta, dweight, dbias) &&
      dbias)
    ColumnSum(rt, dy2, *dbias, accumulate);
}

}  // namespace

void AddBias(const cl::Runtime& rt, const Tensor& y, const Tensor& bias) {
  RequireContiguous(y, "AddBias", "y");
  CheckBias(y, bias, "AddBias");
  LaunchBiasAdd(rt, y, bias, /*relu=*/false);
}

void ColumnSum(const cl::Runtime& rt, const Tensor& dy, const Tensor& db, bool accumulate) {
  RequireContiguous(dy, "ColumnSum", "dy");
  RequireContiguous(db, "ColumnSum", "db");
  if (db.numel() != dy.cols()) {
    throw Error("ColumnSum: db " + db.ShapeString() + " does not match dy " + dy.ShapeString());
  }
  const int rows = static_cast<int>(dy.rows()), cols = static_cast<int>(dy.cols());
  const int blocks = (rows + kRowsPerBlock - 1) / kRowsPerBlock;
  const cl::Buffer partial = rt.Scratch(static_cast<size_t>(blocks) * cols * sizeof(float));
  cl::Kernel k = rt.GetKernel("linear.cl", "column_sum_partial");
  k.SetArgs(dy.buffer, dy.offset_arg(), partial, rows, cols, kRowsPerBlock, blocks);
  rt.Launch2D(k, (cols + 7) / 8, blocks);
  FinishColumnSum(rt, partial, db, cols, blocks, accumulate);
}

void LinearNoBiasForward(const cl::Runtime& rt, const Tensor& x, const Tensor& weight,
                         const Tensor& y) {
  CheckLinearShapes(x, weight, y, "LinearForward", "y");
  RequireContiguous(weight, "LinearForward", "weight");
  GemmWeights(rt, AsMatrix(x, "LinearForward", "x"), weight, AsMatrix(y, "LinearForward", "y"));
}

namespace {

// y = x W^T + bias, then ReLU when asked: the CPU GEMM adds them as it stores y (GemmWeights),
// other backends in one more pass.
void LinearBiasForward(const cl::Runtime& rt, const Tensor& x, const Tensor& weight,
                       const Tensor& bias, const Tensor& y, bool relu, const char* op) {
  CheckLinearShapes(x, weight, y, op, "y");
  RequireContiguous(weight, op, "weight");
  const Tensor y2 = AsMatrix(y, op, "y");
  CheckBias(y2, bias, op);
  if (!GemmWeights(rt, AsMatrix(x, op, "x"), weight, y2, &bias, relu))
    LaunchBiasAdd(rt, y2, bias, relu);
}

}  // namespace

void LinearForward(const cl::Runtime& rt, const Tensor& x, const Tensor& weight, const Tensor& bias,
                   const Tensor& y) {
  LinearBiasForward(rt, x, weight, bias, y, /*relu=*/false, "LinearForward");
}

void LinearReluForward(const cl::Runtime& rt, const Tensor& x, const Tensor& weight,
                       const Tensor& bias, const Tensor& y) {
  LinearBiasForward(rt, x, weight, bias, y, /*relu=*/true, "LinearReluForward");
}

void LinearBackward(const cl::Runtime& rt, const Tensor& x, const Tensor& weight, const Tensor& dy,
                    const Tensor* dx, const Tensor& dweight, const Tensor& dbias, bool accumulate) {
  CheckLinearShapes(x, weight, dy, "LinearBackward", "dy");
  RequireShape(dweight, weight.shape_vector(), "LinearBackward", "dweight");
  const Tensor dy2 = AsMatrix(dy, "LinearBackward", "dy");
  RequireContiguous(dbias, "LinearBackward", "dbias");
  if (dbias.numel() != dy2.cols())
    throw Error("LinearBackward: dbias " + dbias.ShapeString() + " does not match dy " +
                dy2.ShapeString());
  LinearBackwardGemms(rt, x, weight, dy2, dx, dweight, &dbias, accumulate);
}

void LinearReluBackward(const cl::Runtime& rt, const Tensor& x, const Tensor& weight,
                        const Tensor& y, const Tensor& dy, const Tensor& d_pre, const Tensor* dx,
                        const Tensor& dweight, const Tensor& dbias, bool accumulate) {
  CheckLinearShapes(x, weight, dy, "LinearReluBackward", "dy");
  RequireShape(dweight, weight.shape_vector(), "LinearReluBackward", "dweight");
  RequireSameSize(y, dy, "LinearReluBackward (y vs dy)");
  RequireSameSize(d_pre, dy, "LinearReluBackward (d_pre vs dy)");
  const Tensor y2 = AsMatrix(y, "LinearReluBackward", "y");
  const Tensor dy2 = AsMatrix(dy, "LinearReluBackward", "dy");
  const Tensor d_pre2 = AsMatrix(d_pre, "LinearReluBackward", "d_pre");
  CheckBias(dy2, dbias, "LinearReluBackward");
  // The CPU backend masks dy and sums d_pre's columns as it packs d_pre^T for dW.
  if (GemmReluWeightGradient(rt, dy2, y2, d_pre2, AsMatrix(x, "LinearReluBackward", "x"),
                             accumulate ? 1.0f : 0.0f, dweight, dbias)) {
    InputGradient(rt, x, weight, d_pre2, dx, accumulate);
    return;
  }
  const int rows = static_cast<int>(dy2.rows()), cols = static_cast<int>(dy2.cols());
  const int blocks = (rows + kRowsPerBlock - 1) / kRowsPerBlock;
  const cl::Buffer partial = rt.Scratch(static_cast<size_t>(blocks) * cols * sizeof(float));
  cl::Kernel mask = rt.GetKernel("linear.cl", "relu_mask_column_sum_partial");
  mask.SetArgs(y2.buffer, y2.offset_arg(), dy2.buffer, dy2.offset_arg(), d_pre2.buffer,
               d_pre2.offset_arg(), partial, rows, cols, kRowsPerBlock, blocks);
  rt.Launch2D(mask, (cols + 7) / 8, blocks);
  FinishColumnSum(rt, partial, dbias, cols, blocks, accumulate);
  LinearBackwardGemms(rt, x, weight, d_pre2, dx, dweight, nullptr, accumulate);
}

}  // namespace silk
