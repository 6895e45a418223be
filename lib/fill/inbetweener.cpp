#include "lib/fill/inbetweener.h"

#include <map>

#include "dataio/feature_stream.h"
#include "dataio/fk.h"
#include "dataio/reconstruct.h"
#include "dataio/skeleton.h"
#include "lib/model/model_io.h"
#include "lib/util/error.h"

namespace silk {

Inbetweener::Inbetweener(const std::string& model_path, const std::string& device, int max_batch)
    : path_(model_path), file_(LoadModelFile(model_path)), max_batch_(max_batch) {
  norm_ = NormalisationOf(file_);
  options_ = DataOptionsOf(file_.meta);
  CheckDataOptions(options_);
  rig_ = ModelFeatureRigOf(file_, model_path);
  try {
    for (const nlohmann::json& joint : file_.meta.skeleton.at("joints"))
      parents_.push_back(joint.at("parent").get<int>());
  } catch (const nlohmann::json::exception& e) {
    throw Error(model_path + ": the skeleton lacks joint parents (" + e.what() + ")");
  }
  skeleton_ = ModelSkeletonOf(file_, model_path);
  const ModelConfig config = ConfigOf(file_.meta);
  CheckWeightsFit(config, file_.tensors, model_path);  // before anything is allocated
  rt_ = std::make_unique<cl::Runtime>(device);
  model_ = std::make_unique<SilkModel>(*rt_, config);
  model_->ImportWeights(file_.tensors);
  rt_->set_weights_frozen(true);  // the weights never change from here: pack them once
  arena_ = std::make_unique<Arena>(*rt_);
  blend_ = InterpolationBlend::OfFillOptions(file_.meta.fill_options, model_path);
}

Inbetweener::~Inbetweener() = default;

void Inbetweener::CheckInput(const Skeleton& skeleton, const FeatureRig& input_rig) const {
  CheckCompatible(file_.meta, SkeletonJson(skeleton),
                  FeatureLayoutJson(skeleton, input_rig, options_));
}

void CorrectToKnownRows(const GapWindow& window, const PoseMatrix& truth, const PoseMatrix& output,
                        PoseMatrix* generated) {
  const int target = window.target_row();
  if (truth.rows() != target + 1 || output.rows() != target + 1 ||
      generated->rows() != target - kContextFrames || truth.cols() != output.cols() ||
      generated->cols() != output.cols())
    throw Error("CorrectToKnownRows: the window, its output and its missing rows do not agree");
  // The rows whose whole pose is given, in order: the start keyframe, the keys, the target.
  std::vector<int> known{window.anchor_row()};
  for (int t = kContextFrames; t < target; ++t)
    if (window.is_key_row(t)) known.push_back(t);
  known.push_back(target);
  for (size_t i = 0; i + 1 < known.size(); ++i) {
    const int lo = known[i], hi = known[i + 1];
    const Eigen::RowVectorXd error_lo = truth.row(lo) - output.row(lo);
    const Eigen::RowVectorXd error_hi = truth.row(hi) - output.row(hi);
    for (int t = lo + 1; t < hi; ++t) {
      const double a = static_cast<double>(t - lo) / (hi - lo);
      generated->row(t - kContextFrames) += (1.0 - a) * error_lo + a * error_hi;
    }
  }
}

namespace {

// The mirror image of a window without a given root path: its known pose rows (context, keys,
// target) and the frames around it mirrored, the velocities computed again from them.
GapWindow MirroredWindow(const GapWindow& w, const MirrorMap& map, const FeatureRig& rig) {
  GapWindow m = w;
  auto mirror = [&](const double* pose, double* out) { MirrorPose(map, rig, pose, out); };
  for (int t = 0; t < m.poses.rows(); ++t)
    if (t < kContextFrames || t == w.target_row() || w.is_key_row(t))
      mirror(w.poses.row(t).data(), m.poses.row(t).data());
  if (w.before_context.size() > 0) mirror(w.before_context.data(), m.before_context.data());
  if (w.after_target.size() > 0) mirror(w.after_target.data(), m.after_target.data());
  SetWindowVelocities(&m);
  return m;
}

}  // namespace

void Inbetweener::Predict(const std::vector<GapWindow>& windows,
                          std::vector<PoseMatrix>* generated) {
  PredictUnblended(windows, generated);
  if (!interpolation_blend_on()) return;
  // Fit on gaps without keys or a given root path (FitInterpolationBlend): applied to those.
  for (size_t i = 0; i < windows.size(); ++i) {
    const GapWindow& w = windows[i];
    const int missing = w.gap.missing();
    const double weight = blend_.WeightFor(missing);
    if (weight <= 0 || !w.keys.empty() || w.root_given) continue;
    const PoseMatrix interpolation = InterpolatePoses(
        w.poses.row(w.anchor_row()).data(), w.poses.row(w.target_row()).data(), w.joints, missing);
    BlendTowards(interpolation, weight, &(*generated)[i]);
  }
}

void Inbetweener::PredictUnblended(const std::vector<GapWindow>& windows,
                                   std::vector<PoseMatrix>* generated) {
  if (!mirror_) {
    PredictOnce(windows, generated);
    return;
  }
  // The mirrored windows go through the same forward passes as the others (one per length).
  // A window with a given root path is filled once: only its trajectory rows are known.
  std::vector<GapWindow> both(windows);
  std::vector<size_t> mirrored_at(windows.size(), 0);  // 0: not mirrored (0 is windows[0])
  for (size_t i = 0; i < windows.size(); ++i) {
    if (windows[i].root_given) continue;
    mirrored_at[i] = both.size();
    both.push_back(MirroredWindow(windows[i], *mirror_, rig_));
  }
  std::vector<PoseMatrix> fills;
  PredictOnce(both, &fills);
  generated->resize(windows.size());
  std::vector<double> back;
  for (size_t i = 0; i < windows.size(); ++i) {
    PoseMatrix rows = std::move(fills[i]);
    if (mirrored_at[i] != 0) {
      const PoseMatrix& mirrored = fills[mirrored_at[i]];
      back.resize(rows.cols());
      for (int t = 0; t < rows.rows(); ++t) {
        MirrorPose(*mirror_, rig_, mirrored.row(t).data(), back.data());
        for (int c = 0; c < rows.cols(); ++c) rows(t, c) = 0.5 * (rows(t, c) + back[c]);
      }
      ApplyKnownRows(windows[i], &rows);  // the keys exactly as given, not their average
    }
    (*generated)[i] = std::move(rows);
  }
}

void Inbetweener::PredictOnce(const std::vector<GapWindow>& windows,
                              std::vector<PoseMatrix>* generated) {
  generated->resize(windows.size());
  const ModelConfig& config = model_->config();
  // Windows of one length share forward passes.
  std::map<int, std::vector<size_t>> by_length;
  for (size_t i = 0; i < windows.size(); ++i) {
    const GapWindow& w = windows[i];
    if (InputFeatureCount(w.joints, options_) != config.d_in ||
        OutputFeatureCount(w.joints, options_) != config.d_out)
      throw Error(path_ + ": the model expects " + std::to_string(config.d_in) + " input and " +
                  std::to_string(config.d_out) + " output values per frame, the input has " +
                  std::to_string(PoseSize(w.joints)) + " pose values (" +
                  std::to_string(InputFeatureCount(w.joints, options_)) + " / " +
                  std::to_string(OutputFeatureCount(w.joints, options_)) + " for velocity " +
                  ToString(options_.velocity) + ")");
    by_length[static_cast<int>(w.poses.rows())].push_back(i);
  }
  for (const auto& length_and_members : by_length) {
    // Plain variables, not a structured binding: the lambdas below capture them, which C++17
    // allows only for variables (clang refuses a captured binding; gcc accepts it).
    const int frames = length_and_members.first;
    const std::vector<size_t>& members = length_and_members.second;
    for (size_t begin = 0; begin < members.size(); begin += max_batch_) {
      const size_t count = std::min(members.size() - begin, static_cast<size_t>(max_batch_));
      const int missing = frames - kContextFrames - 1;
      std::vector<float> input(count * frames * config.d_in, 0.0f);
      // Each window's poses in its canonical frame: the input, and the truth the end correction
      // meets.
      std::vector<PoseMatrix> canonical(count);
      for (size_t k = 0; k < count; ++k) {
        const GapWindow& w = windows[members[begin + k]];
        const int pose_size = PoseSize(w.joints);
        canonical[k] = CanonicalWindowPoses(w);
        PoseMatrix poses = canonical[k];
        const bool local = options_.pose_space == PoseSpace::kLocal;
        if (static_cast<int>(parents_.size()) != w.joints)
          throw Error(path_ + ": the model's skeleton has " + std::to_string(parents_.size()) +
                      " joints, the input " + std::to_string(w.joints));
        auto known_of = [&](int t) {
          if (t < kContextFrames || t >= kContextFrames + missing) return RowKnown::kAll;
          if (w.is_key_row(t)) return RowKnown::kKey;
          return w.root_given ? RowKnown::kRootOnly : RowKnown::kNone;
        };
        // Rows with a whole pose (context, keys, target) in local rotations for --pose-space
        // local; a root-only row has no rotations to convert.
        for (int t = 0; local && t < frames; ++t)
          if (known_of(t) == RowKnown::kAll || known_of(t) == RowKnown::kKey)
            LocalPoseOfRootPose(poses.row(t).data(), parents_, poses.row(t).data());
        const int values = InputValueCount(w.joints, options_);
        auto put = [&](int t, const double* raw, RowKnown known) {
          WriteInputRow(raw, known, w.joints, norm_, options_,
                        input.data() + (k * frames + t) * config.d_in);
        };
        std::vector<double> raw(values);
        for (int t = 0; t < frames; ++t) {
          const RowKnown known = known_of(t);
          if (known == RowKnown::kNone) continue;  // zero in normalised space
          for (int c = 0; c < values; ++c)
            raw[c] = c < pose_size ? poses(t, c) : w.velocities(t, c - pose_size);
          put(t, raw.data(), known);
        }
        if (options_.fill == MissingFill::kSlerp) {
          if (!w.keys.empty() || w.root_given)
            throw Error(path_ +
                        ": a model trained with --fill slerp cannot take keys inside a "
                        "gap or a given root path");
          const std::vector<double> filled =
              SlerpMissingInputs(poses.row(w.anchor_row()).data(), poses.row(w.target_row()).data(),
                                 parents_, missing, w.fps, options_);
          for (int m = 0; m < missing; ++m)
            put(kContextFrames + m, filled.data() + static_cast<size_t>(m) * values,
                RowKnown::kAll);
        }  // else the missing rows stay zero in normalised space
      }
      arena_->Reset();
      Tensor x = arena_->Alloc({static_cast<int64_t>(count) * frames, config.d_in});
      Upload(*rt_, x, input);
      const std::vector<float> output =
          Download(*rt_, model_->Forward(*arena_, x, static_cast<int>(count), frames));
      for (size_t k = 0; k < count; ++k) {
        const GapWindow& w = windows[members[begin + k]];
        const int pose_size = PoseSize(w.joints);
        // With --velocity full the output row is [pose, velocity]: only the pose is used. Every
        // row, for the end correction; the missing ones are the result.
        PoseMatrix all(frames, pose_size);
        for (int t = 0; t < frames; ++t) {
          const float* y = output.data() + (k * frames + t) * config.d_out;
          for (int c = 0; c < pose_size; ++c)
            all(t, c) = y[c] * norm_.output_std[c] + norm_.output_mean[c];
          if (options_.pose_space == PoseSpace::kLocal)
            RootPoseOfLocalPose(all.row(t).data(), parents_, all.row(t).data());
          // A damaged model's output is refused here: the end correction could cancel it out.
          for (int c = 0; c < pose_size; ++c)
            if (!FitsFloat32(all(t, c)))
              throw Error(path_ + ": the model's output (window row " + std::to_string(t) +
                          ", value " + std::to_string(c) +
                          ") is not finite or beyond float32: a damaged model file?");
        }
        PoseMatrix rows = all.middleRows(kContextFrames, missing);
        if (end_correction_) CorrectToKnownRows(w, canonical[k], all, &rows);
        WorldOfCanonical(w, &rows);
        ApplyKnownRows(w, &rows);  // keys and a given root path exactly as given
        (*generated)[members[begin + k]] = std::move(rows);
      }
    }
  }
}

PoseFiller Inbetweener::Filler() {
  return [this](const std::vector<GapWindow>& windows, std::vector<PoseMatrix>* generated) {
    Predict(windows, generated);
  };
}

}  // namespace silk
