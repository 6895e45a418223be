#include "lib/train/validation.h"

#include <algorithm>
#include <cmath>

#include "dataio/features.h"

namespace silk {

std::vector<WindowRef> PickValidationWindows(const std::vector<WindowRef>& windows, int count) {
  std::vector<WindowRef> picked;
  const size_t keep = std::min(windows.size(), static_cast<size_t>(count));
  for (size_t i = 0; i < keep; ++i) picked.push_back(windows[i * windows.size() / keep]);
  return picked;
}

double MissingFramePositionError(const std::vector<float>& predicted, const Batch& batch,
                                 const Normalisation& norm, int joints) {
  const int d = batch.d_out;
  double sum = 0;
  int64_t count = 0;
  auto world = [&](const float* normalised, int j, double* out) {
    double pose[4 + 3];
    for (int k = 0; k < 4; ++k) pose[k] = normalised[k] * norm.output_std[k] + norm.output_mean[k];
    for (int k = 0; k < 3; ++k) {
      const int i = 4 + 3 * j + k;
      pose[4 + k] = normalised[i] * norm.output_std[i] + norm.output_mean[i];
    }
    const Vec3 p = GroundFrame::OfPose(pose).ToWorld(Vec3(pose[4], pose[5], pose[6]));
    for (int k = 0; k < 3; ++k) out[k] = p[k];
  };
  for (int b = 0; b < batch.batch; ++b) {
    for (int t = kContextFrames; t < kContextFrames + batch.missing; ++t) {
      const size_t row = (size_t(b) * batch.frames + t) * d;
      for (int j = 0; j < joints; ++j) {
        double p[3], q[3];
        world(predicted.data() + row, j, p);
        world(batch.outputs.data() + row, j, q);
        sum += std::sqrt((p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]) +
                         (p[2] - q[2]) * (p[2] - q[2]));
        ++count;
      }
    }
  }
  return count ? sum / count : 0.0;
}

ValidationSet::ValidationSet(const TrainingCorpus& corpus, const std::vector<WindowRef>& windows,
                             int shard, const Normalisation& norm, const DataOptions& data_options,
                             int joints)
    : norm_(norm), joints_(joints) {
  for (int missing : {5, 15, 30}) {
    // A run with shorter gaps (--max-missing below 30) has no window for the longer ones.
    if (missing > data_options.max_missing) continue;
    for (size_t begin = 0; begin + shard <= windows.size(); begin += shard) {
      std::vector<WindowRef> part(windows.begin() + begin, windows.begin() + begin + shard);
      batches_.push_back(MakeBatch(corpus, part, missing, norm, data_options));
    }
  }
}

ValidationScore ValidationSet::Score(const cl::Runtime& rt, ShardPass& pass) const {
  double l1 = 0, position = 0;
  for (const Batch& b : batches_) {
    pass.Upload(b);
    const Tensor y = pass.Run(b.frames, false, b.batch);
    l1 += Download(rt, pass.loss())[0];
    position += MissingFramePositionError(Download(rt, y), b, norm_, joints_);
  }
  const double n = static_cast<double>(batches_.size());
  return {l1 / n, position / n};
}

}  // namespace silk
