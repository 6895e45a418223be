#include "lib/windows/layout.h"

#include <algorithm>
#include <cmath>

#include "dataio/feature_stream.h"
#include "dataio/rotation.h"
#include "lib/util/error.h"
#include "lib/windows/gaps.h"

namespace silk {

// ---- Options ----

void CheckDataOptions(const DataOptions& options) {
  if (options.window_offset < 1) {
    throw Error("--window-offset must be at least 1, not " + std::to_string(options.window_offset));
  }
  if (options.max_missing < kMinMissing || options.max_missing > kMaxMissingLimit) {
    throw Error("--max-missing must be in " + std::to_string(kMinMissing) + ".." +
                std::to_string(kMaxMissingLimit) + ", not " + std::to_string(options.max_missing));
  }
  if (options.known_mask && options.fill != MissingFill::kZeros) {
    throw Error("known-mask inputs (keys, a given root path) need --fill zeros, not --fill " +
                ToString(options.fill));
  }
}

PoseSpace ParsePoseSpace(const std::string& text) {
  if (text == "root") return PoseSpace::kRoot;
  if (text == "local") return PoseSpace::kLocal;
  throw Error("--pose-space must be root or local, not '" + text + "'");
}

VelocityMode ParseVelocityMode(const std::string& text) {
  if (text == "none") return VelocityMode::kNone;
  if (text == "input") return VelocityMode::kInput;
  if (text == "full") return VelocityMode::kFull;
  throw Error("--velocity must be none, input or full, not '" + text + "'");
}

MissingFill ParseMissingFill(const std::string& text) {
  if (text == "zeros") return MissingFill::kZeros;
  if (text == "slerp") return MissingFill::kSlerp;
  throw Error("--fill must be zeros or slerp, not '" + text + "'");
}

std::string ToString(PoseSpace value) { return value == PoseSpace::kRoot ? "root" : "local"; }

std::string ToString(VelocityMode value) {
  switch (value) {
    case VelocityMode::kNone:
      return "none";
    case VelocityMode::kInput:
      return "input";
    case VelocityMode::kFull:
      return "full";
  }
  return "?";
}

std::string ToString(MissingFill value) { return value == MissingFill::kZeros ? "zeros" : "slerp"; }

int InputValueCount(int joints, const DataOptions& options) {
  return options.velocity == VelocityMode::kNone ? PoseSize(joints) : InputSize(joints);
}

int InputFeatureCount(int joints, const DataOptions& options) {
  return InputValueCount(joints, options) + (options.known_mask ? kControlColumns : 0);
}

void ExtendNormalisationForMask(int joints, const DataOptions& options, Normalisation* norm) {
  if (!options.known_mask) return;
  const size_t values = InputValueCount(joints, options);
  if (norm->input_mean.size() != values || norm->input_std.size() != values) return;
  norm->input_mean.resize(values + kKnownMaskColumns, 0.0);
  // float32-rounded, as the model file holds it: training and inference see the same values.
  norm->input_std.resize(values + kKnownMaskColumns,
                         static_cast<double>(static_cast<float>(1.0 / kMaskInputScale)));
  for (int c = 0; c < kGivenRootColumns; ++c) {
    norm->input_mean.push_back(norm->input_mean[c]);
    norm->input_std.push_back(norm->input_std[c]);
  }
}

void WriteInputRow(const double* raw, RowKnown known, int joints, const Normalisation& norm,
                   const DataOptions& options, float* row) {
  const int values = InputValueCount(joints, options);
  const int pose_size = PoseSize(joints);
  if (!options.known_mask && known != RowKnown::kAll && known != RowKnown::kNone)
    throw Error(
        "this model has no known-mask inputs: it cannot take keys inside a gap or a "
        "given root path (fine-tune it with silk train --init-from ... --extra-keys P "
        "--known-root P)");
  int given = 0;  // values [0, given) are z-scored, the rest stay 0
  switch (known) {
    case RowKnown::kAll:
      given = values;
      break;
    case RowKnown::kKey:
      given = pose_size;
      break;
    case RowKnown::kRootOnly:
      given = 0;  // the path goes to the given-root columns
      break;
    case RowKnown::kNone:
      given = 0;
      break;
  }
  for (int c = 0; c < values; ++c)
    row[c] =
        c < given ? static_cast<float>((raw[c] - norm.input_mean[c]) / norm.input_std[c]) : 0.0f;
  if (!options.known_mask) return;
  double flags[kKnownMaskColumns];
  flags[kMaskRoot] = known != RowKnown::kNone ? 1.0 : 0.0;
  flags[kMaskPose] = known == RowKnown::kAll || known == RowKnown::kKey ? 1.0 : 0.0;
  flags[kMaskVelocity] = known == RowKnown::kAll ? 1.0 : 0.0;
  for (int m = 0; m < kKnownMaskColumns; ++m)
    row[values + m] =
        static_cast<float>((flags[m] - norm.input_mean[values + m]) / norm.input_std[values + m]);
  for (int c = 0; c < kGivenRootColumns; ++c) {
    const int column = values + kKnownMaskColumns + c;
    row[column] =
        known == RowKnown::kRootOnly
            ? static_cast<float>((raw[c] - norm.input_mean[column]) / norm.input_std[column])
            : 0.0f;
  }
}

int OutputFeatureCount(int joints, const DataOptions& options) {
  return options.velocity == VelocityMode::kFull ? InputSize(joints) : PoseSize(joints);
}

nlohmann::json SkeletonJson(const Skeleton& skeleton) {
  FeatureStreamHeader header;
  header.skeleton = skeleton;
  return nlohmann::json::parse(FeatureStreamHeaderJson(header))["skeleton"];
}

Skeleton SkeletonOfJson(const nlohmann::json& skeleton, const std::string& source_name) {
  // A feature stream header holds the skeleton in the same form: its reader checks it.
  // A stand-in skeleton of as many joints gives the header its pose layout.
  const size_t joints =
      skeleton.is_object() && skeleton.contains("joints") && skeleton["joints"].is_array()
          ? skeleton["joints"].size()
          : 0;
  if (joints == 0) throw Error(source_name + ": the skeleton has no joints");
  FeatureStreamHeader header;
  for (size_t j = 0; j < joints; ++j) {
    Joint joint;
    joint.name = "j" + std::to_string(j);
    joint.parent = static_cast<int>(j) - 1;
    joint.channels.push_back(Channel{true, 0});
    header.skeleton.joints.push_back(joint);
  }
  nlohmann::json text = nlohmann::json::parse(FeatureStreamHeaderJson(header));
  text["skeleton"] = skeleton;
  return FeatureStreamHeaderOfJson(text.dump(), source_name).skeleton;
}

nlohmann::json FeatureLayoutJson(const Skeleton& skeleton, const FeatureRig& rig,
                                 const DataOptions& options) {
  const int joints = skeleton.joint_count();
  nlohmann::json layout = {
      {"pelvis", rig.pelvis},
      {"pelvis_name",
       rig.pelvis >= 0 && rig.pelvis < joints ? skeleton.joints[rig.pelvis].name : std::string()},
      {"forward_axis", FormatForwardAxis(rig.forward)},
      {"pose_space", ToString(options.pose_space)},
      {"velocity", ToString(options.velocity)},
      {"fill", ToString(options.fill)},
      {"keypos", options.keyframe_position},
      {"d_in", InputFeatureCount(joints, options)},
      {"d_out", OutputFeatureCount(joints, options)}};
  // Only when on, so that the layout of a model without it stays what older files hold.
  if (options.known_mask) {
    layout["known_mask"] = true;
    layout["known_mask_columns"] = {"root",          "pose",         "velocity",
                                    "given_root_x",  "given_root_z", "given_root_cos",
                                    "given_root_sin"};
  }
  return layout;
}

std::vector<int> JointParents(const Skeleton& skeleton) {
  std::vector<int> parents;
  for (int j = 0; j < skeleton.joint_count(); ++j) {
    const int parent = skeleton.joints[j].parent;
    if (parent >= j) {
      throw Error("joint " + std::to_string(j) + " '" + skeleton.joints[j].name +
                  "' comes before its parent " + std::to_string(parent));
    }
    parents.push_back(parent);
  }
  return parents;
}

void LocalPoseOfRootPose(const double* root_pose, const std::vector<int>& parents,
                         double* local_pose) {
  const int joints = static_cast<int>(parents.size());
  const int offset = PoseRotationOffset(joints);
  std::vector<Mat3> rotations(joints);
  for (int j = 0; j < joints; ++j) rotations[j] = SixDToMatrix(root_pose + offset + 6 * j);
  if (local_pose != root_pose) std::copy(root_pose, root_pose + offset, local_pose);
  for (int j = 0; j < joints; ++j) {
    const Mat3 local =
        parents[j] < 0 ? rotations[j] : Mat3(rotations[parents[j]].transpose() * rotations[j]);
    const Vec6 six = MatrixTo6D(local);
    std::copy(six.data(), six.data() + 6, local_pose + offset + 6 * j);
  }
}

void RootPoseOfLocalPose(const double* local_pose, const std::vector<int>& parents,
                         double* root_pose) {
  const int joints = static_cast<int>(parents.size());
  const int offset = PoseRotationOffset(joints);
  std::vector<Mat3> rotations(joints);
  for (int j = 0; j < joints; ++j) {
    const Mat3 local = SixDToMatrix(local_pose + offset + 6 * j);
    rotations[j] = parents[j] < 0 ? local : Mat3(rotations[parents[j]] * local);
  }
  if (local_pose != root_pose) std::copy(local_pose, local_pose + offset, root_pose);
  for (int j = 0; j < joints; ++j) {
    const Vec6 six = MatrixTo6D(rotations[j]);
    std::copy(six.data(), six.data() + 6, root_pose + offset + 6 * j);
  }
}

std::vector<double> SlerpMissingInputs(const double* start_pose, const double* target_pose,
                                       const std::vector<int>& parents, int missing, double fps,
                                       const DataOptions& options) {
  const int joints = static_cast<int>(parents.size());
  const int pose_size = PoseSize(joints);
  const int d_in = InputValueCount(joints, options);
  const PoseMatrix poses = InterpolatePoses(start_pose, target_pose, joints, missing);
  std::vector<double> rows(static_cast<size_t>(missing) * d_in, 0.0);
  for (int m = 0; m < missing; ++m) {
    double* row = rows.data() + static_cast<size_t>(m) * d_in;
    for (int c = 0; c < pose_size; ++c) row[c] = poses(m, c);
    if (options.velocity == VelocityMode::kNone) continue;
    // Forward difference, as a frame from the target on uses (t, t+1): the last missing frame
    // pairs with the target keyframe itself.
    const double* next = m + 1 < missing ? poses.row(m + 1).data() : target_pose;
    if (options.pose_space == PoseSpace::kLocal) {
      // Velocities are always those of the root-space poses.
      std::vector<double> a(pose_size), b(pose_size);
      RootPoseOfLocalPose(poses.row(m).data(), parents, a.data());
      RootPoseOfLocalPose(next, parents, b.data());
      VelocityOf(a.data(), b.data(), joints, fps, row + pose_size);
    } else {
      VelocityOf(poses.row(m).data(), next, joints, fps, row + pose_size);
    }
  }
  return rows;
}

}  // namespace silk
