#include "lib/model/model_io.h"

#include <filesystem>

#include "dataio/features.h"
#include "dataio/joint_map.h"
#include "lib/util/error.h"
#include "lib/util/sha256.h"

namespace silk {

namespace {

HostTensor VectorTensor(const std::vector<double>& values) {
  return HostTensor({static_cast<int64_t>(values.size())},
                    std::vector<float>(values.begin(), values.end()));
}

std::vector<double> VectorOf(const ModelFile& file, const char* name) {
  const HostTensor& t = file.tensors.at(name);
  return std::vector<double>(t.data.begin(), t.data.end());
}

}  // namespace

ModelFile MakeModelFile(const SilkModel& model, const Normalisation& norm,
                        const nlohmann::json& skeleton, const nlohmann::json& feature_layout,
                        int64_t step, const nlohmann::json& training_options) {
  const ModelConfig& c = model.config();
  if (!feature_layout.is_object() || feature_layout.value("keypos", false) != c.keypos)
    throw Error(std::string("the feature layout's keypos does not match the model (") +
                (c.keypos ? "with" : "without") + " a keyframe-position embedding)");
  ModelFile file;
  file.meta.config = c;
  file.meta.skeleton = skeleton;
  file.meta.feature_layout = feature_layout;
  file.meta.training_step = step;
  file.meta.training_options = training_options;
  file.tensors = model.ExportWeights();
  file.tensors[kNormInputMean] = VectorTensor(norm.input_mean);
  file.tensors[kNormInputStd] = VectorTensor(norm.input_std);
  file.tensors[kNormOutputMean] = VectorTensor(norm.output_mean);
  file.tensors[kNormOutputStd] = VectorTensor(norm.output_std);
  return file;
}

ModelConfig ConfigOf(const ModelMetadata& meta) {
  ModelConfig c = meta.config;
  // A layout without the key (older files) means no keyframe-position embedding.
  try {
    c.keypos = meta.feature_layout.value("keypos", false);
  } catch (const nlohmann::json::exception& e) {
    throw Error(std::string("model feature layout: keypos is not a boolean: ") + e.what());
  }
  c.Validate();
  return c;
}

void CheckWeightsFit(const ModelConfig& config, const std::map<std::string, HostTensor>& tensors,
                     const std::string& where) {
  auto expect = [&](const std::string& name, std::vector<int64_t> shape) {
    auto it = tensors.find(name);
    if (it == tensors.end()) {
      throw Error(where + ": has no tensor '" + name +
                  "' (metadata: " + std::to_string(config.layers) + " layers, d_model " +
                  std::to_string(config.d_model) + ")");
    }
    if (it->second.shape != shape) {
      std::string expected;
      for (int64_t d : shape) expected += (expected.empty() ? "" : ", ") + std::to_string(d);
      throw Error(where + ": tensor '" + name + "' does not have the shape [" + expected +
                  "] that the metadata's sizes give");
    }
  };
  expect("inp.weight", {config.d_model, config.d_in});
  expect("out.weight", {config.d_out, config.d_model});
  expect("layers.0.f1.weight", {config.d_ff, config.d_model});
  // Stops at the first missing layer, so the loop is bounded by the tensors of the file.
  int present = 0;
  while (present < config.layers &&
         tensors.count("layers." + std::to_string(present) + ".o.weight"))
    ++present;
  if (present != config.layers ||
      tensors.count("layers." + std::to_string(config.layers) + ".o.weight")) {
    throw Error(where + ": metadata 'layers' = " + std::to_string(config.layers) +
                " does not match the layers whose weights the file holds");
  }
}

Normalisation NormalisationOf(const ModelFile& file) {
  Normalisation n;
  n.input_mean = VectorOf(file, kNormInputMean);
  n.input_std = VectorOf(file, kNormInputStd);
  n.output_mean = VectorOf(file, kNormOutputMean);
  n.output_std = VectorOf(file, kNormOutputStd);
  return n;
}

DataOptions DataOptionsOf(const ModelMetadata& meta) {
  const nlohmann::json& layout = meta.feature_layout;
  DataOptions options;
  // A key the layout lacks (a file older than the switch) means the default.
  try {
    if (layout.contains("pose_space"))
      options.pose_space = ParsePoseSpace(layout.at("pose_space").get<std::string>());
    if (layout.contains("velocity"))
      options.velocity = ParseVelocityMode(layout.at("velocity").get<std::string>());
    if (layout.contains("fill"))
      options.fill = ParseMissingFill(layout.at("fill").get<std::string>());
    if (layout.contains("keypos")) options.keyframe_position = layout.at("keypos").get<bool>();
    if (layout.contains("known_mask")) options.known_mask = layout.at("known_mask").get<bool>();
  } catch (const nlohmann::json::exception& e) {
    throw Error(std::string("model feature layout is incomplete: ") + e.what());
  }
  if (meta.training_options.contains("window_offset"))
    options.window_offset = meta.training_options["window_offset"].get<int>();
  return options;
}

Skeleton ModelSkeletonOf(const ModelFile& file, const std::string& path) {
  return SkeletonOfJson(file.meta.skeleton, path);
}

FeatureRig ModelFeatureRigOf(const ModelFile& file, const std::string& path) {
  FeatureRig rig;
  try {
    rig.pelvis = file.meta.feature_layout.at("pelvis").get<int>();
    rig.forward = ParseForwardAxis(file.meta.feature_layout.at("forward_axis").get<std::string>());
  } catch (const nlohmann::json::exception& e) {
    throw Error(path + ": the feature layout lacks the pelvis or forward axis (" + e.what() + ")");
  }
  return rig;
}

RigProfile ModelRigProfile(const ModelFile& file, const std::string& path) {
  const Skeleton skeleton = ModelSkeletonOf(file, path);
  if (DataOptionsOf(file.meta).pose_space != PoseSpace::kRoot)
    throw Error(path + ": a model trained with --pose-space local cannot fill clips of other rigs");
  const int joints = skeleton.joint_count();
  const std::vector<double> mean = NormalisationOf(file).input_mean;
  if (static_cast<int>(mean.size()) < PoseSize(joints))
    throw Error(path + ": its input statistics are shorter than one pose");
  std::vector<double> pose(mean.begin(), mean.begin() + PoseSize(joints));
  pose[0] = pose[1] = 0;  // the mean pose at the origin, facing +X
  pose[2] = 1;
  pose[3] = 0;
  Motion still;
  still.skeleton = skeleton;
  still.frame_count = 1;
  still.values.assign(skeleton.channel_count(), 0.0);
  const JointMap map = FindJointMap(still);
  return ProfileOfPoses(skeleton, map, {GlobalPoseOfFeatures(pose.data(), joints)});
}

double ModelFramesPerSecond(const ModelFile& file) {
  const nlohmann::json& options = file.meta.training_options;
  if (options.is_object() && options.contains("fps") && options["fps"].is_number())
    return options["fps"].get<double>();
  return 30.0;
}

void NameInitFromByFile(nlohmann::json* training_options) {
  if (!training_options->is_object() || !training_options->contains("init_from") ||
      !(*training_options)["init_from"].is_string())
    return;
  const std::string recorded = (*training_options)["init_from"].get<std::string>();
  const std::filesystem::path path(recorded);
  if (path.filename().string() == recorded) return;  // a file name already
  std::error_code error;
  if (!training_options->contains("init_from_sha256") &&
      std::filesystem::is_regular_file(path, error))
    (*training_options)["init_from_sha256"] = Sha256HexOfFile(recorded);
  (*training_options)["init_from"] = path.filename().string();
}

}  // namespace silk
