#include "lib/fill/through_map.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "dataio/features.h"
#include "dataio/fk.h"
#include "dataio/reconstruct.h"
#include "lib/fill/fill_clip.h"
#include "lib/fill/inbetweener.h"
#include "lib/model/model_io.h"
#include "lib/util/error.h"
#include "lib/windows/contacts.h"
#include "lib/windows/layout.h"

namespace silk {

RigProfile ModelRigProfile(const Inbetweener& model) {
  return ModelRigProfile(model.model_file(), model.path());
}

double ModelFramesPerSecond(const Inbetweener& model) {
  return ModelFramesPerSecond(model.model_file());
}

namespace {

// A local pose of `skeleton` from a world pose.
LocalPose LocalOfGlobal(const Skeleton& skeleton, const GlobalPose& pose) {
  LocalPose local;
  const int joints = skeleton.joint_count();
  local.rotation.resize(joints);
  local.translation.resize(joints);
  for (int j = 0; j < joints; ++j) {
    const int p = skeleton.joints[j].parent;
    local.rotation[j] = p < 0 ? pose.rotation[j] : Mat3(pose.rotation[p].transpose() * pose.rotation[j]);
    local.translation[j] =
        p < 0 ? pose.position[j] : Vec3(pose.rotation[p].transpose() * (pose.position[j] - pose.position[p]));
  }
  return local;
}

Mat3 SlerpMatrix(const Mat3& a, const Mat3& b, double w) {
  return QuatToMatrix(Slerp(MatrixToQuat(a), MatrixToQuat(b), w));
}

}  // namespace

void FillMotionThroughMap(Motion* motion, const RigBridge& bridge, const FeatureRig& model_rig,
                          const std::vector<Gap>& gaps, const PoseFiller& filler,
                          const std::vector<IkChain>& model_chains,
                          const ThroughMapControl& control) {
  const Skeleton& skeleton = motion->skeleton;
  const Skeleton& model_skeleton = bridge.to_model.to().skeleton;
  const int joints = skeleton.joint_count();
  const int channels = skeleton.channel_count();
  const double model_frame_time = 1.0 / bridge.model_fps;
  const double ratio = FramesPerFrame(motion->fps(), bridge.model_fps);  // per model frame
  const std::vector<int> keys = ValidateKeys(control.keys, gaps);
  std::vector<std::pair<int, std::vector<double>>> written;  // frame, channel values
  for (const Gap& gap : gaps) {
    // The given frames of this gap: its start, its keys, its keyframe.
    std::vector<int> known{gap.a};
    for (int k : keys)
      if (k > gap.a && k < gap.b) known.push_back(k);
    known.push_back(gap.b);
    const double first_context = gap.a - (kContextFrames - 1) * ratio;
    if (first_context < -1e-9)
      throw Error("gap " + GapName(gap) + ": the model needs " + std::to_string(kContextFrames) +
                  " frames at " + std::to_string(static_cast<int>(std::lround(bridge.model_fps))) +
                  " fps up to frame " + std::to_string(gap.a) + ", i.e. the gap must start at frame " +
                  std::to_string(static_cast<int>(std::ceil((kContextFrames - 1) * ratio - 1e-9))) +
                  " or later at this clip's " + std::to_string(motion->fps()) + " fps");
    // The model's frames: the context (and the frame before it, for its velocity), each stretch
    // between two given frames cut into whole model frames, the keyframe and the frame after.
    std::vector<double> positions;
    if (gap.a - kContextFrames * ratio >= -1e-9) positions.push_back(gap.a - kContextFrames * ratio);
    for (int k = kContextFrames - 1; k >= 1; --k) positions.push_back(gap.a - k * ratio);
    std::vector<int> known_row, steps;
    for (size_t i = 0; i + 1 < known.size(); ++i) {
      const int u = known[i], v = known[i + 1];
      const int n = std::max(1, static_cast<int>(std::lround((v - u) / ratio)));
      known_row.push_back(static_cast<int>(positions.size()));
      steps.push_back(n);
      for (int s = 0; s < n; ++s) positions.push_back(u + (v - u) * static_cast<double>(s) / n);
    }
    known_row.push_back(static_cast<int>(positions.size()));
    positions.push_back(gap.b);
    if (gap.b + ratio <= motion->frame_count - 1 + 1e-9) positions.push_back(gap.b + ratio);

    Motion model_clip =
        RetargetMotion(SampleMotion(*motion, positions, model_frame_time), bridge.to_model);
    FillControl model_control;
    for (size_t i = 1; i + 1 < known_row.size(); ++i) model_control.keys.push_back(known_row[i]);
    if (control.root_keep) {
      model_control.root = true;
      model_control.root_facing_defined =
          FacingDefinedFrames(PosesOf(model_clip, model_rig), model_rig);
    }
    if (control.foot_lock) {
      model_control.feet = FindFootJoints(model_skeleton);
      if (model_control.feet.empty())
        throw Error("--foot-lock auto: the model's skeleton has no foot joints found by name");
      model_control.parents = JointParents(model_skeleton);
      const double scale = bridge.to_model.scale();
      model_control.contacts.height = control.contacts.height * scale;
      model_control.contacts.speed = control.contacts.speed * scale * ratio;
    }
    const Gap model_gap{known_row.front(), known_row.back()};
    FillMotion(&model_clip, model_rig, {model_gap}, filler, model_chains, model_control);

    // Back at the clip's own frame times: the given frames' rows (for the round trip's error
    // there) and every generated frame.
    std::vector<double> back_positions;
    std::vector<int> back_frames;
    for (size_t i = 0; i + 1 < known.size(); ++i) {
      const int u = known[i], v = known[i + 1];
      back_positions.push_back(known_row[i]);
      back_frames.push_back(u);
      for (int f = u + 1; f < v; ++f) {
        back_positions.push_back(known_row[i] + static_cast<double>(f - u) / (v - u) * steps[i]);
        back_frames.push_back(f);
      }
    }
    back_positions.push_back(known_row.back());
    back_frames.push_back(gap.b);
    const Motion back = SampleMotion(model_clip, back_positions, motion->frame_time);

    // Every frame's local pose on the input rig, before the correction.
    std::vector<LocalPose> given(known.size());
    for (size_t i = 0; i < known.size(); ++i) given[i] = LocalPoseOf(*motion, known[i]);
    std::vector<LocalPose> round_trip(back_frames.size());
    std::vector<size_t> segment_of(back_frames.size());
    std::vector<double> weight_of(back_frames.size());
    std::vector<Mat3> undriven(joints);
    size_t segment = 0;
    for (size_t i = 0; i < back_frames.size(); ++i) {
      const int f = back_frames[i];
      while (segment + 2 < known.size() && f >= known[segment + 1]) ++segment;
      const int u = known[segment], v = known[segment + 1];
      const double w = static_cast<double>(f - u) / (v - u);
      segment_of[i] = segment;
      weight_of[i] = w;
      // Joints no slot names: interpolated in their parent's frame between the given frames.
      for (int j = 0; j < joints; ++j)
        undriven[j] = SlerpMatrix(given[segment].rotation[j], given[segment + 1].rotation[j], w);
      round_trip[i] = LocalOfGlobal(
          skeleton, bridge.to_input.Retarget(GlobalPoseOf(back, static_cast<int>(i)), &undriven));
    }
    // The round trip's error at each given frame, per joint: rotation given * trip^-1 and
    // translation given - trip.
    std::vector<std::vector<Mat3>> rotation_error(known.size(), std::vector<Mat3>(joints));
    std::vector<std::vector<Vec3>> translation_error(known.size(), std::vector<Vec3>(joints));
    for (size_t i = 0, k = 0; i < back_frames.size() && k < known.size(); ++i) {
      if (back_frames[i] != known[k]) continue;
      for (int j = 0; j < joints; ++j) {
        rotation_error[k][j] = given[k].rotation[j] * round_trip[i].rotation[j].transpose();
        translation_error[k][j] = given[k].translation[j] - round_trip[i].translation[j];
      }
      ++k;
    }
    std::vector<double> previous(motion->frame(gap.a), motion->frame(gap.a) + channels);
    for (size_t i = 0; i < back_frames.size(); ++i) {
      const int f = back_frames[i];
      if (std::find(known.begin(), known.end(), f) != known.end()) {
        previous.assign(motion->frame(f), motion->frame(f) + channels);
        continue;
      }
      const size_t s = segment_of[i];
      const double w = weight_of[i];
      LocalPose local = round_trip[i];
      for (int j = 0; j < joints; ++j) {
        local.rotation[j] =
            SlerpMatrix(rotation_error[s][j], rotation_error[s + 1][j], w) * local.rotation[j];
        local.translation[j] +=
            (1 - w) * translation_error[s][j] + w * translation_error[s + 1][j];
      }
      std::vector<double> line(channels);
      ChannelsOfGlobalPose(skeleton, ForwardKinematics(skeleton, local), previous.data(),
                           line.data());
      for (double value : line)
        if (!std::isfinite(value))
          throw Error("fill: the retargeted fill of gap " + GapName(gap) + " is not finite");
      previous = line;
      written.emplace_back(f, std::move(line));
    }
  }
  for (const auto& frame_and_line : written)
    std::copy(frame_and_line.second.begin(), frame_and_line.second.end(),
              motion->frame(frame_and_line.first));
}

std::string DescribeMapping(const JointMap& input_map, const Skeleton& input,
                            const JointMap& model_map, const Skeleton& model,
                            const std::string& other, const std::string& unmapped_fate) {
  int mapped = 0;
  for (int s = 0; s < kSlotCount; ++s) mapped += input_map.joint[s] >= 0 ? 1 : 0;
  const std::vector<int> unmapped = input_map.unmapped(input);
  std::string text = "mapped " + std::to_string(mapped) + " of the input's " +
                     std::to_string(input.joint_count()) + " joints onto the " + other + "'s " +
                     std::to_string(model.joint_count()) + " (input: " + input_map.found_by +
                     "; " + other + ": " + model_map.found_by + ")";
  if (!unmapped.empty()) {
    text += "; unmapped, " + unmapped_fate + ": ";
    const size_t shown = std::min<size_t>(unmapped.size(), 6);
    for (size_t i = 0; i < shown; ++i)
      text += (i ? ", " : "") + input.joints[unmapped[i]].name;
    if (unmapped.size() > shown) text += " and " + std::to_string(unmapped.size() - shown) + " more";
  }
  return text;
}

}  // namespace silk
