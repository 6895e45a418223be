#include "lib/eval/methods.h"

#include "dataio/fk.h"
#include "dataio/reconstruct.h"
#include "lib/util/error.h"

namespace silk {

namespace {

// Frame f of a benchmark window's FK as a GlobalPose.
GlobalPose GlobalPoseOfClip(const GlobalClip& global, int f) {
  GlobalPose pose;
  pose.rotation.resize(global.joint_count);
  pose.position.resize(global.joint_count);
  for (int j = 0; j < global.joint_count; ++j) {
    pose.rotation[j] = global.rotation(f, j).toRotationMatrix();
    pose.position[j] = global.position(f, j);
  }
  return pose;
}

}  // namespace

PoseMatrix BenchmarkWindowPoses(const BenchmarkSkeleton& fk_skeleton, const BenchmarkWindow& window,
                                const FeatureRig& rig, int frames) {
  const GlobalClip global = ForwardKinematics(fk_skeleton, window.local, 0, frames);
  PoseMatrix poses(frames, PoseSize(fk_skeleton.joint_count()));
  for (int f = 0; f < frames; ++f) PoseOfGlobal(GlobalPoseOfClip(global, f), rig, poses.row(f).data());
  return poses;
}

Motion BenchmarkWindowMotion(const Skeleton& skeleton, const BenchmarkSkeleton& fk_skeleton,
                             const BenchmarkWindow& window, int frames, double frame_time) {
  const int joints = fk_skeleton.joint_count();
  if (skeleton.joint_count() != joints)
    throw Error("benchmark: the test skeleton has " + std::to_string(skeleton.joint_count()) +
                " joints, the benchmark's " + std::to_string(joints));
  Motion motion;
  motion.skeleton = skeleton;
  // The root's offset stays: its position comes from the root position channels.
  for (int j = 1; j < joints; ++j) motion.skeleton.joints[j].offset = fk_skeleton.offsets[j];
  motion.frame_time = frame_time;
  motion.frame_count = frames;
  const int channels = skeleton.channel_count();
  motion.values.assign(static_cast<size_t>(frames) * channels, 0.0);
  const GlobalClip global = ForwardKinematics(fk_skeleton, window.local, 0, frames);
  for (int f = 0; f < frames; ++f)
    ChannelsOfGlobalPose(motion.skeleton, GlobalPoseOfClip(global, f),
                         f > 0 ? motion.frame(f - 1) : nullptr, motion.frame(f));
  return motion;
}

Method FillBenchmarkMethod(const FillMethod& fill_method, std::shared_ptr<void> keep_alive,
                           const Skeleton& skeleton, const BenchmarkSkeleton& fk_skeleton,
                           double frame_time, IkMode ik, const std::string& name,
                           const EvalCondition& condition, bool foot_lock) {
  Method method;
  method.name = name;
  method.condition = condition;
  FillRequest request;
  request.clip_name = name;
  request.ik = ik;
  request.foot_lock = foot_lock;
  if (foot_lock && FindFootJoints(skeleton).empty())
    throw Error(name + ": foot lock: no foot joints found in the skeleton");
  // The ground truth's own trajectory, as --root keep.
  if (condition.root_keep) request.root = RootSource::kKeep;
  method.predict_batch = [fill_method, keep_alive, skeleton, fk_skeleton, frame_time, condition,
                          request](const std::vector<const BenchmarkWindow*>& windows, int n,
                                   std::vector<LocalClip>* predictions) {
    if (windows.empty()) return;
    const int joints = skeleton.joint_count();
    const int context = kContextFrames;
    // Frames 0 .. context + n + 1: the frame after the target feeds the target's velocity.
    const int used = std::min(context + n + 2, windows[0]->local.frame_count);
    FillRequest window_request = request;
    window_request.gaps = {Gap{context - 1, context + n}};
    if (condition.key_mid) window_request.keys = {context + KeyIndexOf(n)};
    std::vector<Motion> motions;
    motions.reserve(windows.size());
    for (const BenchmarkWindow* w : windows)
      motions.push_back(BenchmarkWindowMotion(skeleton, fk_skeleton, *w, used, frame_time));
    std::vector<Motion*> pointers;
    for (Motion& motion : motions) pointers.push_back(&motion);
    FillClips(pointers, std::vector<FillRequest>(windows.size(), window_request), fill_method);
    for (size_t i = 0; i < windows.size(); ++i) {
      LocalClip& out = (*predictions)[i];
      for (int k = 0; k < n; ++k) {
        const LocalPose local = LocalPoseOf(motions[i], context + k);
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

Method ModelBenchmarkMethod(std::shared_ptr<Inbetweener> model, FillMethod method,
                            const Skeleton& skeleton, const BenchmarkSkeleton& fk_skeleton,
                            double frame_time, IkMode ik, const std::string& name,
                            const EvalCondition& condition, bool foot_lock) {
  model->CheckInput(skeleton, model->rig());
  if ((condition.key_mid || condition.root_keep) && !model->known_mask())
    throw Error(model->path() +
                " has no known-mask inputs: it cannot be scored with --keys mid or --root keep");
  method.model = model.get();
  return FillBenchmarkMethod(method, model, skeleton, fk_skeleton, frame_time, ik, name,
                             condition, foot_lock);
}

}  // namespace silk
