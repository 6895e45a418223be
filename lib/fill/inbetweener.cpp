#include "lib/inference.h"

#include <map>

#include "dataio/error.h"
#include "dataio/feature_stream.h"
#include "dataio/fk.h"
#include "dataio/reconstruct.h"
#include "lib/model_io.h"

namespace silk {

Inbetweener::Inbetweener(const std::string& model_path, const std::string& device, int max_batch)
    : path_(model_path), file_(LoadModelFile(model_path)), max_batch_(max_batch) {
  norm_ = NormalisationOf(file_);
  options_ = DataOptionsOf(file_.meta);
  CheckDataOptions(options_);
  const nlohmann::json& layout = file_.meta.feature_layout;
  try {
    rig_.pelvis = layout.at("pelvis").get<int>();
    ParseForwardAxis(layout.at("forward_axis").get<std::string>(), &rig_);
  } catch (const nlohmann::json::exception& e) {
    throw Error(model_path + ": the feature layout lacks the pelvis or forward axis (" + e.what() +
                ")");
  }
  try {
    for (const nlohmann::json& joint : file_.meta.skeleton.at("joints"))
      parents_.push_back(joint.at("parent").get<int>());
  } catch (const nlohmann::json::exception& e) {
    throw Error(model_path + ": the skeleton lacks joint parents (" + e.what() + ")");
  }
  const ModelConfig config = ConfigOf(file_.meta);
  CheckWeightsFit(config, file_.tensors, model_path);  // before anything is allocated
  rt_ = std::make_unique<cl::Runtime>(device);
  model_ = std::make_unique<SilkModel>(*rt_, config);
  model_->ImportWeights(file_.tensors);
  rt_->set_weights_frozen(true);  // the weights never change from here: pack them once
  arena_ = std::make_unique<Arena>(*rt_);
}

Inbetweener::~Inbetweener() = default;

void Inbetweener::CheckInput(const Skeleton& skeleton, const FeatureRig& input_rig) const {
  CheckCompatible(file_.meta, SkeletonJson(skeleton),
                  FeatureLayoutJson(skeleton, input_rig, options_));
}

void Inbetweener::Predict(const std::vector<GapWindow>& windows,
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
  for (const auto& [frames, members] : by_length) {
    for (size_t begin = 0; begin < members.size(); begin += max_batch_) {
      const size_t count = std::min(members.size() - begin, static_cast<size_t>(max_batch_));
      const int missing = frames - kFillContextFrames - 1;
      std::vector<float> input(count * frames * config.d_in, 0.0f);
      for (size_t k = 0; k < count; ++k) {
        const GapWindow& w = windows[members[begin + k]];
        const int pose_size = PoseSize(w.joints);
        PoseMatrix poses = CanonicalWindowPoses(w);
        const bool local = options_.pose_space == PoseSpace::kLocal;
        if (static_cast<int>(parents_.size()) != w.joints)
          throw Error(path_ + ": the model's skeleton has " + std::to_string(parents_.size()) +
                      " joints, the input " + std::to_string(w.joints));
        for (int t = 0; local && t < frames; ++t)
          if (t < kFillContextFrames || t >= kFillContextFrames + missing)
            LocalPoseOfRootPose(poses.row(t).data(), parents_, poses.row(t).data());
        auto put = [&](int t, const double* raw) {
          float* row = input.data() + (k * frames + t) * config.d_in;
          for (int c = 0; c < config.d_in; ++c)
            row[c] = static_cast<float>((raw[c] - norm_.input_mean[c]) / norm_.input_std[c]);
        };
        std::vector<double> raw(config.d_in);
        for (int t = 0; t < frames; ++t) {
          if (t >= kFillContextFrames && t < kFillContextFrames + missing) continue;
          for (int c = 0; c < config.d_in; ++c)
            raw[c] = c < pose_size ? poses(t, c) : w.velocities(t, c - pose_size);
          put(t, raw.data());
        }
        if (options_.fill == MissingFill::kSlerp) {
          const std::vector<double> filled =
              SlerpMissingInputs(poses.row(w.anchor_row()).data(), poses.row(w.target_row()).data(),
                                 parents_, missing, w.fps, options_);
          for (int m = 0; m < missing; ++m)
            put(kFillContextFrames + m, filled.data() + static_cast<size_t>(m) * config.d_in);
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
        // With --velocity full the output row is [pose, velocity]: only the pose is used.
        PoseMatrix rows(missing, pose_size);
        for (int m = 0; m < missing; ++m) {
          const float* y = output.data() + (k * frames + kFillContextFrames + m) * config.d_out;
          for (int c = 0; c < pose_size; ++c)
            rows(m, c) = y[c] * norm_.output_std[c] + norm_.output_mean[c];
        }
        if (options_.pose_space == PoseSpace::kLocal)
          for (int m = 0; m < missing; ++m)
            RootPoseOfLocalPose(rows.row(m).data(), parents_, rows.row(m).data());
        WorldOfCanonical(w, &rows);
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

PoseMatrix BenchmarkWindowPoses(const BenchmarkSkeleton& fk_skeleton, const BenchmarkWindow& window,
                                const FeatureRig& rig, int frames) {
  const int joints = fk_skeleton.joint_count();
  const GlobalClip global = ForwardKinematics(fk_skeleton, window.local, 0, frames);
  PoseMatrix poses(frames, PoseSize(joints));
  GlobalPose pose;
  pose.rotation.resize(joints);
  pose.position.resize(joints);
  for (int f = 0; f < frames; ++f) {
    for (int j = 0; j < joints; ++j) {
      pose.rotation[j] = global.rotation(f, j).toRotationMatrix();
      pose.position[j] = global.position(f, j);
    }
    PoseOfGlobal(pose, rig, poses.row(f).data());
  }
  return poses;
}

Method PoseFillerBenchmarkMethod(PoseFiller filler, const FeatureRig& rig, const Skeleton& skeleton,
                                 const BenchmarkSkeleton& fk_skeleton,
                                 const std::vector<IkChain>& ik_chains, const std::string& name) {
  Method method;
  method.name = name;
  method.predict_batch = [filler, rig, skeleton, fk_skeleton, ik_chains](
                             const std::vector<const BenchmarkWindow*>& windows, int n,
                             std::vector<LocalClip>* predictions) {
    if (windows.empty()) return;
    const int joints = skeleton.joint_count();
    const int context = kFillContextFrames;
    // Frames 0 .. context + n + 1: the frame after the target feeds the target's velocity.
    const int used = std::min(context + n + 2, windows[0]->local.frame_count);
    std::vector<GapWindow> gap_windows;
    std::vector<PoseMatrix> all_poses;
    for (const BenchmarkWindow* w : windows) {
      all_poses.push_back(BenchmarkWindowPoses(fk_skeleton, *w, rig, used));
      gap_windows.push_back(
          GapWindowsOf(all_poses.back(), 30.0, {Gap{context - 1, context + n}})[0]);
    }
    std::vector<PoseMatrix> generated(windows.size());
    filler(gap_windows, &generated);
    ReconstructOptions reconstruct;
    reconstruct.ik_chains = ik_chains;
    for (size_t i = 0; i < windows.size(); ++i) {
      // Frames context-1 .. context+n: the start keyframe, the generated frames, the target.
      PoseMatrix span(n + 2, PoseSize(joints));
      span.row(0) = all_poses[i].row(context - 1);
      span.block(1, 0, n, span.cols()) = generated[i];
      span.row(n + 1) = all_poses[i].row(context + n);
      const Motion motion = MotionOfPoses(span, skeleton, 1.0 / 30.0, reconstruct);
      LocalClip& out = (*predictions)[i];
      for (int k = 0; k < n; ++k) {
        const LocalPose local = LocalPoseOf(motion, k + 1);
        for (int j = 0; j < joints; ++j) out.rotation(k, j) = Quat(local.rotation[j]);
        out.root_positions[k] = local.translation[0];
      }
    }
  };
  method.predict = [batch = method.predict_batch](const BenchmarkWindow& window, int n,
                                                  LocalClip* prediction) {
    std::vector<LocalClip> predictions{*prediction};
    batch({&window}, n, &predictions);
    *prediction = predictions[0];
  };
  return method;
}

Method ModelBenchmarkMethod(std::shared_ptr<Inbetweener> model, const Skeleton& skeleton,
                            const BenchmarkSkeleton& fk_skeleton,
                            const std::vector<IkChain>& ik_chains, const std::string& name) {
  model->CheckInput(skeleton, model->rig());
  // The filler keeps the model alive as long as the method exists.
  PoseFiller filler = [model](const std::vector<GapWindow>& windows,
                              std::vector<PoseMatrix>* generated) {
    model->Predict(windows, generated);
  };
  return PoseFillerBenchmarkMethod(filler, model->rig(), skeleton, fk_skeleton, ik_chains, name);
}

}  // namespace silk
