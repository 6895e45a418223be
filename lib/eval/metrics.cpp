#include "lib/eval/metrics.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "dataio/rotation.h"
#include "lib/util/error.h"

namespace silk {

namespace {

constexpr double kNpssPowerFloor = 1e-8;  // TST's guard against a zero total power
constexpr int kBatchSize = 64;

void CheckPrediction(const LocalClip& prediction, int n, int joints, const std::string& method,
                     const BenchmarkWindow& window) {
  const std::string where =
      method + " on " + window.file + " frame " + std::to_string(window.start) + ": ";
  if (prediction.frame_count != n || prediction.joint_count != joints ||
      static_cast<int>(prediction.rotations.size()) != n * joints ||
      static_cast<int>(prediction.root_positions.size()) != n) {
    throw Error(where + "the prediction is not " + std::to_string(n) + " frames x " +
                std::to_string(joints) + " joints");
  }
  for (const Quat& q : prediction.rotations) {
    if (!q.coeffs().allFinite() || q.norm() < 1e-6) {
      throw Error(where + "the prediction has a non-finite or zero quaternion");
    }
  }
  for (const Vec3& p : prediction.root_positions) {
    if (!p.allFinite()) throw Error(where + "the prediction has a non-finite root position");
  }
}

// Unit quaternions per joint and frame (a prediction may hand in unnormalised ones).
void Normalise(LocalClip* clip) {
  for (Quat& q : clip->rotations) q.normalize();
}

}  // namespace

std::vector<double> InterpolationWeights(int n) {
  std::vector<double> weights(n);
  for (int k = 1; k <= n; ++k) weights[k - 1] = static_cast<double>(k) / (n + 1);
  return weights;
}

int KeyIndexOf(int n) {
  const int a = -1, b = n;  // transition indices of the gap's keyframes
  return a + (b - a) / 2;
}

namespace {

// --root keep for a baseline: the root's horizontal position of the ground truth, and its
// facing where both facings are defined (FacingDefined: not lying on the back or front, where
// turning the prediction by the difference of two ill-defined yaws spins the whole body).
void KeepRoot(const LocalClip& gt, int context, int n, const ForwardAxis& forward,
              LocalClip* prediction) {
  for (int k = 0; k < n; ++k) {
    const Quat& truth = gt.rotation(context + k, 0);
    Quat& root = prediction->rotation(k, 0);
    if (FacingDefined(truth, forward) && FacingDefined(root, forward)) {
      const Quat turn = FacingYaw(truth, forward) * FacingYaw(root, forward).inverse();
      root = (turn * root).normalized();
    }
    prediction->root_positions[k].x() = gt.root_positions[context + k].x();
    prediction->root_positions[k].z() = gt.root_positions[context + k].z();
  }
}

// The known frames of the transition: -1 (the last context frame), the key (--keys mid), n
// (the target); indices k of window frame context + k.
std::vector<int> KnownIndices(const EvalCondition& condition, int n) {
  std::vector<int> known{-1};
  if (condition.key_mid) known.push_back(KeyIndexOf(n));
  known.push_back(n);
  return known;
}

}  // namespace

Method ZeroVelocityMethod(int context, const EvalCondition& condition, const ForwardAxis& forward) {
  Method method;
  method.name = "zero-velocity";
  method.condition = condition;
  method.predict = [context, condition, forward](const BenchmarkWindow& window, int n,
                                                 LocalClip* prediction) {
    const LocalClip& gt = window.local;
    const int key = condition.key_mid ? KeyIndexOf(n) : n;
    for (int k = 0; k < n; ++k) {
      const int source = k >= key ? context + key : context - 1;
      for (int j = 0; j < gt.joint_count; ++j) {
        prediction->rotation(k, j) = gt.rotation(source, j);
      }
      prediction->root_positions[k] = gt.root_positions[source];
    }
    if (condition.root_keep) KeepRoot(gt, context, n, forward, prediction);
  };
  return method;
}

Method InterpolationMethod(int context, const EvalCondition& condition,
                           const ForwardAxis& forward) {
  Method method;
  method.name = "interpolation";
  method.condition = condition;
  method.predict = [context, condition, forward](const BenchmarkWindow& window, int n,
                                                 LocalClip* prediction) {
    const LocalClip& gt = window.local;
    const std::vector<int> known = KnownIndices(condition, n);
    for (size_t s = 0; s + 1 < known.size(); ++s) {
      const int from = known[s], to = known[s + 1];
      const int last = context + from;
      const int target = context + to;
      const std::vector<double> weights = InterpolationWeights(to - from - 1);
      for (int k = from + 1; k < to; ++k) {
        const double w = weights[k - from - 1];
        for (int j = 0; j < gt.joint_count; ++j) {
          prediction->rotation(k, j) = Slerp(gt.rotation(last, j), gt.rotation(target, j), w);
        }
        prediction->root_positions[k] =
            (1.0 - w) * gt.root_positions[last] + w * gt.root_positions[target];
      }
      if (to < n) {  // the key itself
        for (int j = 0; j < gt.joint_count; ++j)
          prediction->rotation(to, j) = gt.rotation(target, j);
        prediction->root_positions[to] = gt.root_positions[target];
      }
    }
    if (condition.root_keep) KeepRoot(gt, context, n, forward, prediction);
  };
  return method;
}

Method GroundTruthMethod(int context) {
  Method method;
  method.name = "ground truth";
  method.predict = [context](const BenchmarkWindow& window, int n, LocalClip* prediction) {
    const LocalClip& gt = window.local;
    for (int k = 0; k < n; ++k) {
      for (int j = 0; j < gt.joint_count; ++j)
        prediction->rotation(k, j) = gt.rotation(context + k, j);
      prediction->root_positions[k] = gt.root_positions[context + k];
    }
  };
  return method;
}

double PositionError(const std::vector<Vec3>& pred, const std::vector<Vec3>& gt,
                     const std::vector<double>& position_std) {
  if (pred.size() != gt.size() || 3 * gt.size() != position_std.size()) {
    throw Error("L2P: " + std::to_string(pred.size()) + " vs " + std::to_string(gt.size()) +
                " joints for " + std::to_string(position_std.size()) + " std values");
  }
  double sum = 0.0;
  for (size_t j = 0; j < gt.size(); ++j) {
    for (int a = 0; a < 3; ++a) {
      const double d = (pred[j][a] - gt[j][a]) / position_std[3 * j + a];
      sum += d * d;
    }
  }
  return std::sqrt(sum);
}

double QuaternionError(const std::vector<Quat>& pred, const std::vector<Quat>& gt) {
  if (pred.size() != gt.size()) {
    throw Error("L2Q: " + std::to_string(pred.size()) + " vs " + std::to_string(gt.size()) +
                " joints");
  }
  double sum = 0.0;
  for (size_t j = 0; j < gt.size(); ++j) sum += (pred[j].coeffs() - gt[j].coeffs()).squaredNorm();
  return std::sqrt(sum);
}

void AlignSigns(const std::vector<Quat>& anchor, int joint_count, std::vector<Quat>* rotations) {
  if (static_cast<int>(anchor.size()) != joint_count || joint_count <= 0 ||
      rotations->size() % joint_count != 0) {
    throw Error("sign alignment: " + std::to_string(anchor.size()) + " anchors for " +
                std::to_string(joint_count) + " joints");
  }
  const size_t frames = rotations->size() / joint_count;
  for (int j = 0; j < joint_count; ++j) {
    const Quat* previous = &anchor[j];
    for (size_t t = 0; t < frames; ++t) {
      Quat& q = (*rotations)[t * joint_count + j];
      if (previous->coeffs().dot(q.coeffs()) < 0.0) q.coeffs() = -q.coeffs();
      previous = &q;
    }
  }
}

NpssAccumulator::NpssAccumulator(int n) : n_(n) {
  if (n <= 0) throw Error("NPSS: the series length must be positive");
  cos_table_.resize(static_cast<size_t>(n) * n);
  for (int k = 0; k < n; ++k) {
    for (int t = 0; t < n; ++t) {
      // (k * t) mod n keeps the argument small, so the table is exact to rounding.
      cos_table_[static_cast<size_t>(k) * n + t] = std::cos(2.0 * kPi * ((k * t) % n) / n);
    }
  }
  gt_power_.resize(n);
  pred_power_.resize(n);
}

void NpssAccumulator::Add(const double* gt, const double* pred, int stride) {
  double gt_total = 0.0, pred_total = 0.0;
  for (int k = 0; k < n_; ++k) {
    const double* c = &cos_table_[static_cast<size_t>(k) * n_];
    double re_gt = 0.0, re_pred = 0.0;
    for (int t = 0; t < n_; ++t) {
      re_gt += c[t] * gt[static_cast<size_t>(t) * stride];
      re_pred += c[t] * pred[static_cast<size_t>(t) * stride];
    }
    gt_power_[k] = re_gt * re_gt;
    pred_power_[k] = re_pred * re_pred;
    gt_total += gt_power_[k];
    pred_total += pred_power_[k];
  }
  const double gt_scale = gt_total < kNpssPowerFloor ? 0.0 : 1.0 / gt_total;
  const double pred_scale = pred_total < kNpssPowerFloor ? 0.0 : 1.0 / pred_total;
  double cdf_gt = 0.0, cdf_pred = 0.0, emd = 0.0;
  for (int k = 0; k < n_; ++k) {
    cdf_gt += gt_power_[k] * gt_scale;
    cdf_pred += pred_power_[k] * pred_scale;
    emd += std::abs(cdf_pred - cdf_gt);
  }
  weighted_sum_ += gt_total * emd;
  weight_sum_ += gt_total;
}

double NpssAccumulator::Value() const {
  return weight_sum_ > 0.0 ? weighted_sum_ / weight_sum_ : 0.0;
}

double Npss(const std::vector<double>& gt, const std::vector<double>& pred, int windows, int frames,
            int dims) {
  const size_t size = static_cast<size_t>(windows) * frames * dims;
  if (gt.size() != size || pred.size() != size) {
    throw Error("NPSS: arrays of " + std::to_string(gt.size()) + " and " +
                std::to_string(pred.size()) + " values for " + std::to_string(size));
  }
  NpssAccumulator accumulator(frames);
  for (int b = 0; b < windows; ++b) {
    const size_t base = static_cast<size_t>(b) * frames * dims;
    for (int d = 0; d < dims; ++d) accumulator.Add(&gt[base + d], &pred[base + d], dims);
  }
  return accumulator.Value();
}

MetricResult EvaluateMethod(const Benchmark& benchmark, const Method& method, int n) {
  const int context = benchmark.context;
  const BenchmarkSkeleton& skeleton = benchmark.stats.skeleton;
  const int joints = skeleton.joint_count();
  if (n <= 0) throw Error("evaluate: the transition length must be positive");
  if (!method.predict && !method.predict_batch) {
    throw Error("evaluate: method '" + method.name + "' has no predict function");
  }
  MetricResult result;
  result.n = n;
  double l2p_sum = 0.0, l2q_sum = 0.0, skate_sum = 0.0;
  long long scored_frames = 0;
  const int key = method.condition.key_mid ? KeyIndexOf(n) : -1;
  const ContactThresholds thresholds;
  const int dims = 4 * joints;
  NpssAccumulator npss(n);
  std::vector<double> gt_series(static_cast<size_t>(n) * dims),
      pred_series(static_cast<size_t>(n) * dims);
  std::vector<Vec3> gt_pos(joints), pred_pos(joints);
  std::vector<Quat> gt_rot(joints), pred_rot(joints);
  std::vector<Quat> anchor(joints);

  const size_t count = benchmark.windows.size();
  for (size_t first = 0; first < count; first += kBatchSize) {
    const size_t last = std::min(count, first + kBatchSize);
    std::vector<const BenchmarkWindow*> batch;
    for (size_t i = first; i < last; ++i) {
      const BenchmarkWindow& w = benchmark.windows[i];
      if (w.local.frame_count < context + n + 1) {
        throw Error("evaluate: window " + w.file + " frame " + std::to_string(w.start) + " has " +
                    std::to_string(w.local.frame_count) + " frames, fewer than " +
                    std::to_string(context + n + 1) + " needed for n = " + std::to_string(n));
      }
      batch.push_back(&w);
    }
    std::vector<LocalClip> predictions(batch.size());
    for (LocalClip& p : predictions) p.Resize(n, joints);
    if (method.predict_batch) {
      method.predict_batch(batch, n, &predictions);
    } else {
      for (size_t i = 0; i < batch.size(); ++i) method.predict(*batch[i], n, &predictions[i]);
    }

    for (size_t i = 0; i < batch.size(); ++i) {
      const BenchmarkWindow& window = *batch[i];
      LocalClip& prediction = predictions[i];
      CheckPrediction(prediction, n, joints, method.name, window);
      Normalise(&prediction);
      // Frame context-1 (the anchor) and the n transition frames of the ground truth.
      GlobalClip gt = ForwardKinematics(skeleton, window.local, context - 1, n + 1);
      GlobalClip pred = ForwardKinematics(skeleton, prediction, 0, n);
      for (int j = 0; j < joints; ++j) anchor[j] = gt.rotation(0, j);
      std::vector<Quat> gt_transition(gt.rotations.begin() + joints, gt.rotations.end());
      AlignSigns(anchor, joints, &gt_transition);
      AlignSigns(anchor, joints, &pred.rotations);
      for (int t = 0; t < n; ++t) {
        for (int j = 0; j < joints; ++j) {
          gt_pos[j] = gt.position(t + 1, j);
          pred_pos[j] = pred.position(t, j);
          gt_rot[j] = gt_transition[static_cast<size_t>(t) * joints + j];
          pred_rot[j] = pred.rotations[static_cast<size_t>(t) * joints + j];
          for (int k = 0; k < 4; ++k) {
            // (w, x, y, z) order; Eigen's coeffs() is (x, y, z, w).
            const int c = (k + 3) % 4;
            gt_series[static_cast<size_t>(t) * dims + 4 * j + k] = gt_rot[j].coeffs()[c];
            pred_series[static_cast<size_t>(t) * dims + 4 * j + k] = pred_rot[j].coeffs()[c];
          }
        }
        if (t == key) continue;  // given exactly to every method
        l2p_sum += PositionError(pred_pos, gt_pos, benchmark.stats.position_std);
        l2q_sum += QuaternionError(pred_rot, gt_rot);
        ++scored_frames;
      }
      // Foot skate: contacts of the ground truth (anchor frame + transition), speeds of the
      // prediction, each frame from the one before (the anchor for the first).
      for (int foot : benchmark.feet) {
        std::vector<Vec3> truth(n + 1);
        for (int t = 0; t <= n; ++t) truth[t] = gt.position(t, foot);
        const std::vector<char> contact = DetectContacts(truth, thresholds);
        for (int t = 0; t < n; ++t) {
          if (!contact[t + 1]) continue;
          const Vec3 previous = t == 0 ? gt.position(0, foot) : pred.position(t - 1, foot);
          const Vec3 current = pred.position(t, foot);
          skate_sum += std::hypot(current.x() - previous.x(), current.z() - previous.z());
          ++result.contact_frames;
        }
      }
      for (int d = 0; d < dims; ++d) npss.Add(&gt_series[d], &pred_series[d], dims);
      ++result.windows;
    }
  }
  if (result.windows == 0) throw Error("evaluate: the benchmark has no test window");
  const double frames = static_cast<double>(std::max<long long>(scored_frames, 1));
  result.l2p = l2p_sum / frames;
  result.l2q = l2q_sum / frames;
  if (!benchmark.feet.empty())
    result.foot_skate = result.contact_frames > 0 ? skate_sum / result.contact_frames : 0.0;
  result.npss = npss.Value();
  return result;
}

}  // namespace silk
