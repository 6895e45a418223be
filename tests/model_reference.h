#pragma once

// A double-precision CPU forward of the whole SILK model (the arithmetic of
// ../shared/bench/torch_reference.py), for checking the OpenCL model: outputs against it, and
// gradients against its central finite differences. Tensor names are the PyTorch module's.

#include <Eigen/Core>
#include <cmath>
#include <map>
#include <string>
#include <vector>

#include "lib/compute/dropout.h"

namespace silk::test {

using MatD = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct ReferenceModel {
  int d_model = 0, layers = 0, heads = 0, d_ff = 0, d_in = 0, d_out = 0;
  std::map<std::string, MatD> weights;  // 1-D tensors are stored as 1 x n rows
  // Training's dropout of each sublayer's output (lib/compute/dropout.h), with the host's keep
  // test; sample s's rows are first_row + s * frames + t of the draw.
  DropoutDraw dropout;

  const MatD& W(const std::string& name) const { return weights.at(name); }

  static MatD Linear(const MatD& x, const MatD& w, const MatD& b) {
    MatD y = x * w.transpose();
    y.rowwise() += b.row(0);
    return y;
  }

  static MatD LayerNorm(const MatD& x, const MatD& gain, const MatD& bias) {
    MatD y(x.rows(), x.cols());
    for (int r = 0; r < x.rows(); ++r) {
      double mean = x.row(r).mean();
      double var = (x.row(r).array() - mean).square().mean();
      double inv = 1.0 / std::sqrt(var + 1e-5);
      for (int c = 0; c < x.cols(); ++c) y(r, c) = (x(r, c) - mean) * inv * gain(0, c) + bias(0, c);
    }
    return y;
  }

  // R(p) for p = -(T-1)..T-1: (2T-1) x d_head.
  MatD RelativeTable(int frames) const {
    MatD p(2 * frames - 1, 1);
    for (int i = 0; i < 2 * frames - 1; ++i) p(i, 0) = i - (frames - 1);
    MatD h = Linear(p, W("rel.l1.weight"), W("rel.l1.bias"));
    double slope = W("rel.act.weight")(0, 0);
    for (int i = 0; i < h.size(); ++i)
      if (h.data()[i] < 0) h.data()[i] *= slope;
    return Linear(h, W("rel.l2.weight"), W("rel.l2.bias"));
  }

  // y kept or zeroed as the dropout of `site` draws for sample `sample`'s rows.
  MatD Dropped(MatD y, int site, int sample) const {
    if (!dropout.active()) return y;
    const uint64_t key = dropout.SiteKey(site);
    const uint32_t threshold = DropoutThreshold(dropout.probability);
    const int64_t first = dropout.first_row + int64_t{sample} * y.rows();
    for (int r = 0; r < y.rows(); ++r)
      for (int c = 0; c < y.cols(); ++c)
        y(r, c) = DropoutKeeps(key, uint64_t((first + r) * y.cols() + c), threshold)
                      ? y(r, c) / (1.0 - dropout.probability)
                      : 0.0;
    return y;
  }

  // One sample (number `sample` of the batch, for dropout): x is frames x d_in; returns
  // frames x d_out.
  MatD Forward(const MatD& x, int sample = 0) const {
    const int frames = static_cast<int>(x.rows());
    const int d_head = d_model / heads;
    const MatD table = RelativeTable(frames);
    MatD h = Linear(x, W("inp.weight"), W("inp.bias"));
    if (weights.count("keypos.l1.weight")) {
      // Keyframe-position embedding: (i - 9, target - i), the target being the last frame.
      MatD positions(frames, 2);
      for (int i = 0; i < frames; ++i) positions(i, 0) = i - 9, positions(i, 1) = frames - 1 - i;
      MatD e = Linear(positions, W("keypos.l1.weight"), W("keypos.l1.bias"));
      const double slope = W("keypos.act.weight")(0, 0);
      for (int i = 0; i < e.size(); ++i)
        if (e.data()[i] < 0) e.data()[i] *= slope;
      h += Linear(e, W("keypos.l2.weight"), W("keypos.l2.bias"));
    }
    for (int l = 0; l < layers; ++l) {
      const std::string p = "layers." + std::to_string(l) + ".";
      MatD qkv = Linear(LayerNorm(h, W(p + "ln1.weight"), W(p + "ln1.bias")), W(p + "qkv.weight"),
                        W(p + "qkv.bias"));
      MatD attended(frames, d_model);
      for (int head = 0; head < heads; ++head) {
        MatD q = qkv.block(0, head * d_head, frames, d_head);
        MatD k = qkv.block(0, d_model + head * d_head, frames, d_head);
        MatD v = qkv.block(0, 2 * d_model + head * d_head, frames, d_head);
        MatD logits(frames, frames);
        for (int i = 0; i < frames; ++i) {
          for (int j = 0; j < frames; ++j) {
            logits(i, j) = (q.row(i).dot(k.row(j)) + q.row(i).dot(table.row(j - i + frames - 1))) /
                           std::sqrt(static_cast<double>(d_head));
          }
          double top = logits.row(i).maxCoeff();
          logits.row(i) = (logits.row(i).array() - top).exp();
          logits.row(i) /= logits.row(i).sum();
        }
        attended.block(0, head * d_head, frames, d_head) = logits * v;
      }
      h += Dropped(Linear(attended, W(p + "o.weight"), W(p + "o.bias")), 2 * l, sample);
      MatD ff = Linear(LayerNorm(h, W(p + "ln2.weight"), W(p + "ln2.bias")), W(p + "f1.weight"),
                       W(p + "f1.bias"));
      ff = ff.cwiseMax(0.0);
      h += Dropped(Linear(ff, W(p + "f2.weight"), W(p + "f2.bias")), 2 * l + 1, sample);
    }
    return Linear(LayerNorm(h, W("ln.weight"), W("ln.bias")), W("out.weight"), W("out.bias"));
  }

  // Mean absolute error over every output of every sample.
  double L1Loss(const std::vector<MatD>& inputs, const std::vector<MatD>& targets) const {
    double sum = 0;
    size_t count = 0;
    for (size_t s = 0; s < inputs.size(); ++s) {
      MatD y = Forward(inputs[s], static_cast<int>(s));
      sum += (y - targets[s]).cwiseAbs().sum();
      count += y.size();
    }
    return sum / static_cast<double>(count);
  }
};

}  // namespace silk::test
