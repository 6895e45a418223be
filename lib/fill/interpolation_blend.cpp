#include "lib/fill/interpolation_blend.h"

#include <algorithm>
#include <cmath>

#include "dataio/features.h"
#include "lib/fill/inbetweener.h"
#include "lib/util/error.h"
#include "lib/windows/contacts.h"
#include "lib/windows/gaps.h"

namespace silk {

double InterpolationBlend::WeightFor(int missing_frames) const {
  if (missing.empty() || missing_frames > missing.back()) return 0.0;
  if (missing_frames <= missing.front()) return weight.front();
  const auto it = std::lower_bound(missing.begin(), missing.end(), missing_frames);
  const size_t hi = static_cast<size_t>(it - missing.begin());
  if (missing[hi] == missing_frames) return weight[hi];
  const size_t lo = hi - 1;
  const double t = static_cast<double>(missing_frames - missing[lo]) / (missing[hi] - missing[lo]);
  return (1.0 - t) * weight[lo] + t * weight[hi];
}

nlohmann::json InterpolationBlend::ToJson() const {
  return {{"missing", missing}, {"weight", weight}};
}

InterpolationBlend InterpolationBlend::FromJson(const nlohmann::json& json,
                                                const std::string& where) {
  const std::string what = where + ": the interpolation blend ";
  if (!json.is_object() || !json.contains("missing") || !json.contains("weight") ||
      !json["missing"].is_array() || !json["weight"].is_array())
    throw Error(what + "is not {\"missing\": [...], \"weight\": [...]}");
  InterpolationBlend blend;
  for (const nlohmann::json& n : json["missing"]) {
    if (!n.is_number_integer() || n.get<int64_t>() < 1 || n.get<int64_t>() > 100000)
      throw Error(what + "has a gap length that is not an integer in 1..100000");
    const int value = n.get<int>();
    if (!blend.missing.empty() && value <= blend.missing.back())
      throw Error(what + "has gap lengths that are not strictly ascending");
    blend.missing.push_back(value);
  }
  for (const nlohmann::json& w : json["weight"]) {
    if (!w.is_number() || !std::isfinite(w.get<double>()) || w.get<double>() < 0 ||
        w.get<double>() > 1)
      throw Error(what + "has a weight outside [0, 1]");
    blend.weight.push_back(w.get<double>());
  }
  if (blend.missing.size() != blend.weight.size())
    throw Error(what + "has " + std::to_string(blend.missing.size()) + " gap lengths but " +
                std::to_string(blend.weight.size()) + " weights");
  return blend;
}

InterpolationBlend InterpolationBlend::OfFillOptions(const nlohmann::json& fill_options,
                                                     const std::string& where) {
  if (!fill_options.is_object() || !fill_options.contains("interpolation_blend")) return {};
  return FromJson(fill_options.at("interpolation_blend"), where);
}

void BlendTowards(const PoseMatrix& interpolation, double w, PoseMatrix* rows) {
  if (interpolation.rows() != rows->rows() || interpolation.cols() != rows->cols())
    throw Error("blend: the interpolation has another shape than the model's rows");
  *rows = (1.0 - w) * *rows + w * interpolation;
  for (Eigen::Index r = 0; r < rows->rows(); ++r) {
    const double norm = std::hypot((*rows)(r, 2), (*rows)(r, 3));
    // Opposite facings blended half and half have no facing; keep the model's then.
    if (norm > 1e-9) {
      (*rows)(r, 2) /= norm;
      (*rows)(r, 3) /= norm;
    }
  }
}

namespace {

// World positions of every joint of every row, one after another.
std::vector<Vec3> WorldPositions(const PoseMatrix& rows, int joints) {
  std::vector<Vec3> out;
  out.reserve(static_cast<size_t>(rows.rows()) * joints);
  for (Eigen::Index r = 0; r < rows.rows(); ++r)
    for (int j = 0; j < joints; ++j) out.push_back(WorldJointPosition(rows.row(r).data(), joints, j));
  return out;
}

double MeanDistance(const std::vector<Vec3>& a, const std::vector<Vec3>& b) {
  double sum = 0;
  for (size_t i = 0; i < a.size(); ++i) sum += (a[i] - b[i]).norm();
  return a.empty() ? 0.0 : sum / static_cast<double>(a.size());
}

}  // namespace

std::vector<BlendFitRow> FitInterpolationBlend(Inbetweener& model, const std::vector<Motion>& takes,
                                               const BlendFitOptions& options) {
  if (takes.empty()) throw Error("blend: no take to fit on");
  if (options.offset < 1) throw Error("blend: the window offset must be at least 1");
  std::vector<PoseMatrix> poses;
  for (const Motion& take : takes) {
    model.CheckInput(take.skeleton, model.rig());
    poses.push_back(PosesOf(take, model.rig()));
  }
  const bool was_on = model.interpolation_blend_on();
  model.set_interpolation_blend(false);
  std::vector<BlendFitRow> rows;
  try {
    for (int n : options.lengths) {
      if (n < 1) throw Error("blend: gap length " + std::to_string(n) + " is below 1");
      std::vector<GapWindow> windows;
      std::vector<const PoseMatrix*> truth_of;
      for (size_t k = 0; k < takes.size(); ++k) {
        const int frames = takes[k].frame_count;
        for (int s = 0; s + kContextFrames + n + 2 < frames; s += options.offset) {
          const Gap gap{s + kContextFrames - 1, s + kContextFrames + n};
          windows.push_back(GapWindowsOf(poses[k], takes[k].fps(), {gap})[0]);
          truth_of.push_back(&poses[k]);
        }
      }
      BlendFitRow row;
      row.missing = n;
      row.windows = static_cast<int>(windows.size());
      if (windows.empty()) {
        rows.push_back(row);
        continue;
      }
      std::vector<PoseMatrix> generated;
      model.Predict(windows, &generated);
      std::vector<PoseMatrix> interpolated(windows.size());
      InterpolationFiller()(windows, &interpolated);
      double dot = 0, norm = 0;
      std::vector<std::vector<Vec3>> truth(windows.size()), fill(windows.size()),
          interp(windows.size());
      for (size_t i = 0; i < windows.size(); ++i) {
        const int joints = windows[i].joints;
        truth[i] = WorldPositions(truth_of[i]->middleRows(windows[i].gap.a + 1, n), joints);
        fill[i] = WorldPositions(generated[i], joints);
        interp[i] = WorldPositions(interpolated[i], joints);
        for (size_t p = 0; p < truth[i].size(); ++p) {
          const Vec3 d = interp[i][p] - fill[i][p];
          dot += d.dot(truth[i][p] - fill[i][p]);
          norm += d.squaredNorm();
        }
      }
      const double weight = norm > 0 ? std::clamp(dot / norm, 0.0, 1.0) : 0.0;
      double model_sum = 0, interp_sum = 0, blended_sum = 0;
      for (size_t i = 0; i < windows.size(); ++i) {
        PoseMatrix blended = generated[i];
        BlendTowards(interpolated[i], weight, &blended);
        model_sum += MeanDistance(fill[i], truth[i]);
        interp_sum += MeanDistance(interp[i], truth[i]);
        blended_sum += MeanDistance(WorldPositions(blended, windows[i].joints), truth[i]);
      }
      const double count = static_cast<double>(windows.size());
      row.model_error = model_sum / count;
      row.interpolation_error = interp_sum / count;
      row.blended_error = blended_sum / count;
      row.weight = row.blended_error < row.model_error ? weight : 0.0;
      if (row.weight == 0.0) row.blended_error = row.model_error;
      rows.push_back(row);
      if (options.progress)
        options.progress("gap " + std::to_string(n) + ": " + std::to_string(row.windows) +
                         " windows, weight " + std::to_string(row.weight));
    }
  } catch (...) {
    model.set_interpolation_blend(was_on);
    throw;
  }
  model.set_interpolation_blend(was_on);
  return rows;
}

InterpolationBlend BlendOfFit(const std::vector<BlendFitRow>& rows) {
  std::vector<BlendFitRow> sorted = rows;
  std::sort(sorted.begin(), sorted.end(),
            [](const BlendFitRow& a, const BlendFitRow& b) { return a.missing < b.missing; });
  InterpolationBlend blend;
  for (const BlendFitRow& row : sorted) {
    if (!blend.missing.empty() && blend.missing.back() == row.missing) continue;
    blend.missing.push_back(row.missing);
    blend.weight.push_back(row.weight);
  }
  // Above the last length it lists a blend weighs 0: the trailing zeros say nothing more.
  while (!blend.weight.empty() && blend.weight.back() == 0.0) {
    blend.weight.pop_back();
    blend.missing.pop_back();
  }
  return blend;
}

}  // namespace silk
