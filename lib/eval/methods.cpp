#include "lib/eval/methods.h"

#include "dataio/fk.h"
#include "dataio/reconstruct.h"
#include "lib/util/error.h"

namespace silk {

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
                                 const std::vector<IkChain>& ik_chains, const std::string& name,
                                 const EvalCondition& condition, bool foot_lock) {
  Method method;
  method.name = name;
  method.condition = condition;
  const std::vector<int> feet = foot_lock ? FindFootJoints(skeleton) : std::vector<int>();
  if (foot_lock && feet.empty())
    throw Error(name + ": foot lock: no foot joints found in the skeleton");
  const std::vector<int> parents = JointParents(skeleton);
  method.predict_batch = [filler, rig, skeleton, fk_skeleton, ik_chains, condition, feet, parents](
                             const std::vector<const BenchmarkWindow*>& windows, int n,
                             std::vector<LocalClip>* predictions) {
    if (windows.empty()) return;
    const int joints = skeleton.joint_count();
    const int context = kContextFrames;
    // Frames 0 .. context + n + 1: the frame after the target feeds the target's velocity.
    const int used = std::min(context + n + 2, windows[0]->local.frame_count);
    std::vector<GapWindow> gap_windows;
    std::vector<PoseMatrix> all_poses;
    FillControl control;
    if (condition.key_mid) control.keys = {context + KeyIndexOf(n)};
    control.root = condition.root_keep;  // the ground truth's own trajectory
    for (const BenchmarkWindow* w : windows) {
      all_poses.push_back(BenchmarkWindowPoses(fk_skeleton, *w, rig, used));
      if (control.root) control.root_facing_defined = FacingDefinedFrames(all_poses.back(), rig);
      gap_windows.push_back(
          GapWindowsOf(all_poses.back(), 30.0, {Gap{context - 1, context + n}}, control)[0]);
    }
    std::vector<PoseMatrix> generated(windows.size());
    filler(gap_windows, &generated);
    for (size_t i = 0; i < windows.size(); ++i) {
      ApplyKnownRows(gap_windows[i], &generated[i]);
      if (!feet.empty())
        LockFeet(gap_windows[i], feet, parents, ContactThresholds(), &generated[i]);
    }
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
                            const std::vector<IkChain>& ik_chains, const std::string& name,
                            const EvalCondition& condition, bool foot_lock) {
  model->CheckInput(skeleton, model->rig());
  if ((condition.key_mid || condition.root_keep) && !model->known_mask())
    throw Error(model->path() +
                " has no known-mask inputs: it cannot be scored with --keys mid or --root keep");
  // The filler keeps the model alive as long as the method exists.
  PoseFiller filler = [model](const std::vector<GapWindow>& windows,
                              std::vector<PoseMatrix>* generated) {
    model->Predict(windows, generated);
  };
  return PoseFillerBenchmarkMethod(filler, model->rig(), skeleton, fk_skeleton, ik_chains, name,
                                   condition, foot_lock);
}

}  // namespace silk
