#pragma once

// A blend of the model's output towards the interpolation baseline, per gap length
// (docs/fill.md, "Interpolation blend"). Where a gap is short, interpolation is nearly right and
// a model's errors are of the same size as interpolation's but partly independent of them, so a
// mix of the two is closer than either. The weight per length is fit on held-out takes by least
// squares on the joint positions (FitInterpolationBlend, `silk blend`) and stored in the model
// file (ModelMetadata::fill_options); the in-betweener applies it to every gap without keys or
// a given root path.

#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "dataio/skeleton.h"
#include "lib/windows/layout.h"

namespace silk {

class Inbetweener;

struct InterpolationBlend {
  std::vector<int> missing;    // gap lengths (missing frames), strictly ascending
  std::vector<double> weight;  // per length, in [0, 1]: 0 the model's output, 1 interpolation

  bool empty() const { return missing.empty(); }
  // The weight of a gap of `missing` frames: a listed length's own; between two listed lengths
  // linear; below the first the first's; above the last 0 (the model's output).
  double WeightFor(int missing_frames) const;

  // {"missing": [...], "weight": [...]}; FromJson throws a one-line silk::Error naming `where`
  // for anything else (lengths not ascending or below 1, weights outside [0, 1] or not finite,
  // sizes that differ).
  nlohmann::json ToJson() const;
  static InterpolationBlend FromJson(const nlohmann::json& json, const std::string& where);
  // Of a model file's fill_options ("interpolation_blend"); empty when it has none.
  static InterpolationBlend OfFillOptions(const nlohmann::json& fill_options,
                                          const std::string& where);
};

// rows = (1 - w) rows + w interpolation, column by column (the facing's cos and sin then
// rescaled to unit length; the 6D rotations are orthonormalised when poses become rotations).
void BlendTowards(const PoseMatrix& interpolation, double w, PoseMatrix* rows);

struct BlendFitOptions {
  std::vector<int> lengths;  // gap lengths to fit (missing frames)
  int offset = 20;           // frames between the starts of two windows of a take
  std::function<void(const std::string&)> progress;  // one line per length, or nothing
};

// One gap length of the fit. Errors: mean distance of every joint of every generated frame from
// the take's (file units, world frame).
struct BlendFitRow {
  int missing = 0;
  int windows = 0;
  double weight = 0;  // the fit's, 0 where blending did not lower the error
  double model_error = 0;
  double interpolation_error = 0;
  double blended_error = 0;  // with `weight`
};

// For each length, every window of every take (10 context frames, the gap, the keyframe and one
// frame after it; starts `offset` frames apart): the model's fill (as `model` is set: end
// correction, mirror average; its own blend off), the interpolation and the truth. The weight
// is the least-squares one, w = sum (i - m).(t - m) / sum |i - m|^2 over the joint positions,
// clipped to [0, 1]; kept only where the blended error is below the model's. `takes` must be
// of the model's skeleton.
std::vector<BlendFitRow> FitInterpolationBlend(Inbetweener& model, const std::vector<Motion>& takes,
                                               const BlendFitOptions& options);

// The blend of a fit: every row's length and weight, sorted, up to the last weight above 0.
InterpolationBlend BlendOfFit(const std::vector<BlendFitRow>& rows);

}  // namespace silk
