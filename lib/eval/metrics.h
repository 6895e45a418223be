#pragma once

// LaFAN1 benchmark metrics (../shared/spec/lafan1-benchmark.md, section 3): L2P, L2Q, NPSS on
// the transition frames context .. context+n-1 of every test window (the target is frame
// context + n), and the zero-velocity and interpolation baselines.
//
// Plugging a method in (e.g. a trained model): fill a Method with a name and `predict`.
// `predict(window, n, prediction)` receives a canonicalised ground-truth window (all of its
// frames are visible; a method must only use the context frames 0..context-1 and the target
// frame context+n, the Benchmark's `context` is 10) and a LocalClip already sized to n frames x
// J joints. It writes, for each transition frame k = 0..n-1 (window frame context + k), the
// local rotation of every joint (any quaternion sign: outputs are sign-aligned before scoring)
// and the root position, in the window's canonical frame. Bone offsets are the benchmark's
// constant ones (BenchmarkStats::skeleton); predicted bone lengths are not part of the
// protocol. A method that is faster on batches sets `predict_batch` instead (it wins when set).

#include <functional>
#include <string>
#include <vector>

#include "lib/eval/lafan1.h"
#include "lib/windows/contacts.h"
#include "lib/windows/layout.h"

namespace silk {

// What a method is given besides the context and the target (docs/benchmark.md
// "Animator control"): --keys mid, one more key at the gap's middle (KeyIndexOf), --root keep,
// the ground truth's root trajectory (horizontal root position and facing) inside the gap.
struct EvalCondition {
  bool key_mid = false;
  bool root_keep = false;
};
// The transition index k (window frame context + k) of the --keys mid key: the gap runs from
// a = context - 1 to b = context + n, the key is a + (b - a) / 2 (integer division).
int KeyIndexOf(int n);

struct Method {
  std::string name;
  EvalCondition condition;  // what the method was built to use; EvaluateMethod scores the same
  std::function<void(const BenchmarkWindow& window, int n, LocalClip* prediction)> predict;
  // Optional: predictions[i] belongs to windows[i]; each is pre-sized like `predict`'s.
  std::function<void(const std::vector<const BenchmarkWindow*>& windows, int n,
                     std::vector<LocalClip>* predictions)>
      predict_batch;
};

// Every transition frame = the last context frame (local rotations and root position); with
// key_mid the key from the key on. With root_keep (both baselines) the root's horizontal
// position is the ground truth's and its rotation is turned about Y to the ground truth's
// facing (FacingYaw with `forward`).
Method ZeroVelocityMethod(int context = kContextFrames, const EvalCondition& condition = {},
                          const ForwardAxis& forward = {});
// Root LERP and per-joint local SLERP (root included) between the last context frame and the
// target, weights k / (n + 1), k = 1..n; with key_mid piecewise through the key.
Method InterpolationMethod(int context = kContextFrames, const EvalCondition& condition = {},
                           const ForwardAxis& forward = {});
// The ground truth itself (L2P/L2Q/NPSS 0): the reference for the foot-skate column.
Method GroundTruthMethod(int context = kContextFrames);

// Weights k / (n + 1), k = 1..n.
std::vector<double> InterpolationWeights(int n);

// --- Pure metric pieces ----------------------------------------------------------------------

// Per-frame L2P term: sqrt(sum_c ((pred[c] - gt[c]) / std[c])^2) over 3J coordinates.
double PositionError(const std::vector<Vec3>& pred, const std::vector<Vec3>& gt,
                     const std::vector<double>& position_std);
// Per-frame L2Q term: Euclidean distance in R^(4J) of the stacked (w, x, y, z).
double QuaternionError(const std::vector<Quat>& pred, const std::vector<Quat>& gt);

// Sign alignment of a run of frames (frame-major, joint_count per frame): per joint, the
// previous quaternion starts as anchor[joint]; q[t] <- -q[t] whenever dot(previous, q[t]) < 0.
void AlignSigns(const std::vector<Quat>& anchor, int joint_count, std::vector<Quat>* rotations);

// NPSS accumulator over (window, dim) series of one length n: for each series, the real part of
// the length-n DFT over time, power = Re^2, normalised by its total (totals < 1e-8 give a zero
// spectrum, as TST does), cumulative over bins, L1 distance; the result is the mean of these
// distances weighted by the ground-truth total power.
class NpssAccumulator {
 public:
  explicit NpssAccumulator(int n);
  // One series per call: `gt` and `pred` each point to n values `stride` apart.
  void Add(const double* gt, const double* pred, int stride = 1);
  double Value() const;  // 0 when no power was seen
  double total_weight() const { return weight_sum_; }

 private:
  int n_;
  std::vector<double> cos_table_;  // n x n
  std::vector<double> gt_power_, pred_power_;
  double weighted_sum_ = 0.0;
  double weight_sum_ = 0.0;
};

// NPSS of whole arrays laid out (window, frame, dim), as in the reference code.
double Npss(const std::vector<double>& gt, const std::vector<double>& pred, int windows, int frames,
            int dims);

// --- Evaluation --------------------------------------------------------------------------------

struct MetricResult {
  int n = 0;
  int windows = 0;
  double l2p = 0.0;
  double l2q = 0.0;
  double npss = 0.0;
  // Foot skate: the mean horizontal speed (file units per frame, cm for LaFAN1) of the
  // benchmark's foot joints over the transition frames where the ground truth has that foot in
  // contact (DetectContacts, default thresholds, on the ground truth); the speed of frame t is
  // measured from frame t-1 (the last context frame for the first). -1 without feet.
  double foot_skate = -1.0;
  long long contact_frames = 0;  // (foot, frame) pairs in contact in the ground truth
};

// Scores `method` on every window of `benchmark` at transition length n (the same windows for
// every n). With method.condition.key_mid the key frame is left out of L2P and L2Q (every
// method gets it exactly; NPSS needs the whole series and keeps it). Throws silk::Error if a
// window is shorter than context + n + 1 frames or a prediction has the wrong size or
// non-finite values.
MetricResult EvaluateMethod(const Benchmark& benchmark, const Method& method, int n);

}  // namespace silk
