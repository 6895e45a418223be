#include "dataio/fk.h"

#include <string>

#include "lib/util/error.h"

namespace silk {

LocalPose LocalPoseOf(const Motion& motion, int frame) {
  if (frame < 0 || frame >= motion.frame_count) {
    throw Error("fk: frame " + std::to_string(frame) + " is outside 0.." +
                std::to_string(motion.frame_count - 1));
  }
  const Skeleton& skeleton = motion.skeleton;
  const int joint_count = skeleton.joint_count();
  LocalPose local;
  local.rotation.assign(joint_count, Mat3::Identity());
  local.translation.resize(joint_count);
  const double* value = motion.frame(frame);
  for (int j = 0; j < joint_count; ++j) {
    const Joint& joint = skeleton.joints[j];
    Mat3 rotation = Mat3::Identity();
    Vec3 translation = joint.offset;
    for (const Channel& channel : joint.channels) {
      if (channel.is_rotation) {
        rotation = rotation * AxisRotation(channel.axis, *value * kDegToRad);
      } else {
        translation[channel.axis] = *value;
      }
      ++value;
    }
    local.rotation[j] = rotation;
    local.translation[j] = translation;
  }
  return local;
}

GlobalPose ForwardKinematics(const Skeleton& skeleton, const LocalPose& local) {
  const int joint_count = skeleton.joint_count();
  if (static_cast<int>(local.rotation.size()) != joint_count ||
      static_cast<int>(local.translation.size()) != joint_count) {
    throw Error("fk: local pose has " + std::to_string(local.rotation.size()) +
                " joints, skeleton has " + std::to_string(joint_count));
  }
  GlobalPose global;
  global.rotation.resize(joint_count);
  global.position.resize(joint_count);
  for (int j = 0; j < joint_count; ++j) {
    const int parent = skeleton.joints[j].parent;
    if (parent < 0) {
      global.rotation[j] = local.rotation[j];
      global.position[j] = local.translation[j];
    } else {
      global.rotation[j] = global.rotation[parent] * local.rotation[j];
      global.position[j] = global.position[parent] + global.rotation[parent] * local.translation[j];
    }
  }
  return global;
}

GlobalPose GlobalPoseOf(const Motion& motion, int frame) {
  return ForwardKinematics(motion.skeleton, LocalPoseOf(motion, frame));
}

}  // namespace silk
