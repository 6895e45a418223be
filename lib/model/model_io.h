#pragma once

// A trained SILK model <-> its model file: weights by torch name, the normalisation statistics,
// the skeleton and feature layout it was trained for, the data options and training step.

#include <nlohmann/json.hpp>
#include <string>

#include "dataio/retarget.h"
#include "lib/model/model_file.h"
#include "lib/model/silk_model.h"
#include "lib/windows/layout.h"

namespace silk {

ModelFile MakeModelFile(const SilkModel& model, const Normalisation& norm,
                        const nlohmann::json& skeleton, const nlohmann::json& feature_layout,
                        int64_t step, const nlohmann::json& training_options);

// MakeModelFile throws silk::Error if feature_layout's "keypos" (missing = false) differs from
// the model's config().keypos; ConfigOf reads keypos back from it.
ModelConfig ConfigOf(const ModelMetadata& meta);
Normalisation NormalisationOf(const ModelFile& file);
// Throws silk::Error("WHERE: ...") unless `tensors` hold the weights a model of `config`
// needs as far as its sizes go: `layers` layers (no more, no fewer), inp.weight {d_model,
// d_in}, layers.0.f1.weight {d_ff, d_model}, out.weight {d_out, d_model}. Cheap: run it
// before allocating a model, so that a file whose metadata lies (layers=1000000) fails at once
// instead of allocating gigabytes. ImportWeights checks every shape later.
void CheckWeightsFit(const ModelConfig& config, const std::map<std::string, HostTensor>& tensors,
                     const std::string& where);
// The data options recorded in the feature layout (pose space, velocity, fill, keypos, offset);
// a missing key means the default of DataOptions.
DataOptions DataOptionsOf(const ModelMetadata& meta);

// The skeleton the model was trained on and the rig its features use (pelvis, forward axis).
Skeleton ModelSkeletonOf(const ModelFile& file, const std::string& path);
FeatureRig ModelFeatureRigOf(const ModelFile& file, const std::string& path);
// The model's rig for retargeting (dataio/retarget.h), profiled from its mean pose (the pose
// part of its input statistics), without an OpenCL device. Throws silk::Error naming `path` for
// a model whose poses are not root-space.
RigProfile ModelRigProfile(const ModelFile& file, const std::string& path);
// The frame rate the model was trained at (its training options' "fps", else 30).
double ModelFramesPerSecond(const ModelFile& file);

// A model file names the model it was fine-tuned from by file name and SHA-256
// (training_options "init_from", "init_from_sha256"), not by a path of the machine it was
// trained on. For a file whose init_from is still such a path: the path becomes its file name,
// and init_from_sha256 is added when the file can be read there (commands that write a model
// file from another one, silk blend and silk average, call it).
void NameInitFromByFile(nlohmann::json* training_options);

}  // namespace silk
