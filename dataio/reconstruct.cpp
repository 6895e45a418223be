#include "dataio/reconstruct.h"

#include <string>

#include "lib/util/error.h"

namespace silk {

GlobalPose ConsistentGlobalPose(const Skeleton& skeleton, const GlobalPose& predicted) {
  const int joints = skeleton.joint_count();
  GlobalPose pose;
  pose.rotation.resize(joints);
  pose.position.resize(joints);
  for (int j = 0; j < joints; ++j) {
    const Joint& joint = skeleton.joints[j];
    const int p = joint.parent;
    bool has_rotation = false;
    for (const Channel& c : joint.channels) has_rotation = has_rotation || c.is_rotation;
    const Mat3 parent_rotation = p < 0 ? Mat3::Identity() : pose.rotation[p];
    pose.rotation[j] = has_rotation ? predicted.rotation[j] : parent_rotation;
    Vec3 translation = joint.offset;
    if (joint.channels.size() > 0) {
      const Vec3 predicted_translation =
          p < 0 ? predicted.position[j]
                : Vec3(predicted.rotation[p].transpose() *
                       (predicted.position[j] - predicted.position[p]));
      for (const Channel& c : joint.channels) {
        if (!c.is_rotation) translation[c.axis] = predicted_translation[c.axis];
      }
    }
    pose.position[j] = p < 0 ? translation : Vec3(pose.position[p] + parent_rotation * translation);
  }
  return pose;
}

void ChannelsOfGlobalPose(const Skeleton& skeleton, const GlobalPose& pose, const double* previous,
                          double* channels_out) {
  const std::vector<int> offsets = skeleton.channel_offsets();
  for (int j = 0; j < skeleton.joint_count(); ++j) {
    const Joint& joint = skeleton.joints[j];
    if (joint.channels.empty()) continue;
    const int p = joint.parent;
    const Mat3 local =
        p < 0 ? pose.rotation[j] : Mat3(pose.rotation[p].transpose() * pose.rotation[j]);
    const Vec3 translation =
        p < 0 ? pose.position[j]
              : Vec3(pose.rotation[p].transpose() * (pose.position[j] - pose.position[p]));
    const std::vector<int> order = skeleton.rotation_order(j);
    double angles[3] = {0.0, 0.0, 0.0};
    double previous_angles[3] = {0.0, 0.0, 0.0};
    double* out = channels_out + offsets[j];
    if (!order.empty()) {
      if (previous != nullptr) {
        int k = 0;
        for (size_t c = 0; c < joint.channels.size() && k < 3; ++c) {
          if (joint.channels[c].is_rotation) previous_angles[k++] = previous[offsets[j] + c];
        }
      }
      MatrixToEuler(local, order, angles, previous != nullptr ? previous_angles : nullptr);
    }
    int k = 0;
    for (size_t c = 0; c < joint.channels.size(); ++c) {
      const Channel& channel = joint.channels[c];
      out[c] = channel.is_rotation ? (k < 3 ? angles[k++] : 0.0) : translation[channel.axis];
    }
  }
}

Motion MotionOfPoses(const PoseMatrix& poses, const Skeleton& skeleton, double frame_time,
                     const ReconstructOptions& options) {
  const int joints = skeleton.joint_count();
  if (poses.cols() != PoseSize(joints)) {
    throw Error("reconstruct: poses have " + std::to_string(poses.cols()) +
                " values per frame, the skeleton of " + std::to_string(joints) + " joints needs " +
                std::to_string(PoseSize(joints)));
  }
  const int channels = skeleton.channel_count();
  if (!options.seed_channels.empty() &&
      static_cast<int>(options.seed_channels.size()) != channels) {
    throw Error("reconstruct: seed channels have " + std::to_string(options.seed_channels.size()) +
                " values, the skeleton has " + std::to_string(channels) + " channels");
  }
  Motion motion;
  motion.skeleton = skeleton;
  motion.frame_time = frame_time;
  motion.frame_count = static_cast<int>(poses.rows());
  motion.values.assign(static_cast<size_t>(motion.frame_count) * channels, 0.0);
  const double* previous = options.seed_channels.empty() ? nullptr : options.seed_channels.data();
  for (int f = 0; f < motion.frame_count; ++f) {
    const GlobalPose predicted = GlobalPoseOfFeatures(poses.row(f).data(), joints);
    GlobalPose pose = ConsistentGlobalPose(skeleton, predicted);
    const double* root_space_positions = poses.row(f).data() + PosePositionOffset();
    for (const IkChain& chain : options.ik_chains) {
      SolveTwoBoneIk(
          skeleton, chain, predicted.position[chain.end], predicted.position[chain.mid], pose,
          IkTolerance(skeleton, chain, pose, root_space_positions, options.value_precision));
    }
    ChannelsOfGlobalPose(skeleton, pose, previous, motion.frame(f));
    previous = motion.frame(f);
  }
  return motion;
}

}  // namespace silk
