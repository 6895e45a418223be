#pragma once

// silk model and resume files: the safetensors container (https://github.com/huggingface/
// safetensors), so that any safetensors reader (PyTorch, numpy, the Rust crate) opens them.
//
//   u64 little-endian N | N bytes of JSON header, space-padded to a multiple of 8 | tensor bytes
//
// The header maps each tensor name to {"dtype", "shape", "data_offsets": [begin, end]} (offsets
// relative to the first tensor byte) and "__metadata__" to a map of string to string. silk
// stores its structured metadata as JSON-encoded strings there, plus two FNV-1a 64 checksums:
// one of the tensor bytes and one of the rest of the header. See docs/model-file.md.

#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "lib/model/model_config.h"

namespace silk {

// A float32 tensor on the host: row-major data, shape product == data.size().
struct HostTensor {
  std::vector<int64_t> shape;
  std::vector<float> data;

  HostTensor() = default;
  HostTensor(std::vector<int64_t> tensor_shape, std::vector<float> values);
  int64_t element_count() const;                   // product of shape (1 for a scalar, shape {})
  bool operator==(const HostTensor& other) const;  // same shape and bit-identical data
};

// The generic container: a format name and version (checked on load), string metadata and
// named tensors. Model and resume files are two formats of it.
struct TensorFile {
  std::string format;
  int format_version = 1;
  std::map<std::string, std::string> metadata;  // keys "format", "format_version",
                                                // "checksum*" are reserved
  std::map<std::string, HostTensor> tensors;
};

// Writes atomically (silk::WriteFileAtomically). Tensors are stored as F32 in name order.
void SaveTensorFile(const std::string& path, const TensorFile& file);
// Reads and validates everything: header length, JSON, dtypes (F32, F16, F64 read as float),
// shapes against byte lengths, offsets (inside the buffer, contiguous, non-overlapping,
// covering it), both checksums, the format name (must be `expected_format`) and version
// (must be <= `max_version`). Every failure is a silk::Error "PATH: what is wrong".
TensorFile LoadTensorFile(const std::string& path, const std::string& expected_format,
                          int max_version);
// The same on bytes in memory (`path` names them in errors), and the bytes SaveTensorFile
// writes; the fuzz targets use these (tests/fuzz/). A build with
// FUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION defined skips the two checksum comparisons, so
// that mutated files reach the checks behind them.
TensorFile ParseTensorFile(const std::string& bytes, const std::string& path,
                           const std::string& expected_format, int max_version);
std::string FormatTensorFile(const TensorFile& file, const std::string& path);

// ---- Model file: format "silk-model" ----

inline constexpr const char* kModelFormat = "silk-model";
inline constexpr int kModelFormatVersion = 1;

struct ModelMetadata {
  // preset ("paper", "small", "tiny" or "custom") and sizes; keypos mirrors the feature
  // layout's "keypos" (ConfigOf, lib/model/model_io.h).
  ModelConfig config;
  // Filled by the caller; CheckCompatible compares them. skeleton: {"joints": [{"name",
  // "parent", "offset", "channels", "rotation_order", "end_site"}...], ...} as produced by the
  // dataio side; feature_layout: pelvis, forward axis, sizes, ablation switches.
  nlohmann::json skeleton = nlohmann::json::object();
  nlohmann::json feature_layout = nlohmann::json::object();
  int64_t training_step = 0;
  nlohmann::json training_options = nlohmann::json::object();
  // How filling uses the model's output, fit after training for these weights (a fine-tune or
  // an average does not carry it over): {"interpolation_blend": {"missing": [n...], "weight":
  // [w...]}} (lib/fill/interpolation_blend.h). Empty: the raw output. Optional on load.
  nlohmann::json fill_options = nlohmann::json::object();
  // The silk that wrote the file (lib/util/build_info.h): version "0.1.0" and git commit
  // "0123456789ab", "...-dirty" or "unknown". SaveModelFile records the running build's, not
  // these; both are empty for a file written before silk recorded them (it still loads).
  std::string silk_version;
  std::string silk_commit;
};

// Tensor names defined here (the model defines the rest, see docs/model-file.md).
inline constexpr const char* kNormInputMean = "norm.input_mean";    // shape {d_in}
inline constexpr const char* kNormInputStd = "norm.input_std";      // shape {d_in}
inline constexpr const char* kNormOutputMean = "norm.output_mean";  // shape {d_out}
inline constexpr const char* kNormOutputStd = "norm.output_std";    // shape {d_out}

struct ModelFile {
  ModelMetadata meta;
  std::map<std::string, HostTensor> tensors;
};

void SaveModelFile(const std::string& path, const ModelFile& model);
// Validates the container (LoadTensorFile) and the metadata: all sizes present and positive,
// skeleton and feature layout valid JSON objects, the four norm.* tensors present with
// shapes {d_in} / {d_out}.
ModelFile LoadModelFile(const std::string& path);
ModelFile ParseModelFile(const std::string& bytes, const std::string& path);

// Throws silk::Error naming the first difference if a model made for `meta.skeleton` /
// `meta.feature_layout` cannot be used with data of `skeleton` / `feature_layout`: joint
// count, then per joint name and parent (dataio/skeleton.h SkeletonMismatch: "<what>: another
// skeleton than <other>: joint 1 is 'Foot_L' instead of 'LeftFoot'"), then each feature layout
// key ("<what>: another feature layout than <other>: 'forward_axis' is "+X" instead of
// "+Z""). `what` names the data, `other` the model ("the model's", or a file name).
void CheckCompatible(const ModelMetadata& meta, const nlohmann::json& skeleton,
                     const nlohmann::json& feature_layout, const std::string& what = "the input",
                     const std::string& other = "the model's");

// ---- Resume file: format "silk-resume" (optimiser state for `silk train --resume`) ----

inline constexpr const char* kResumeFormat = "silk-resume";
// 2: the weights and statistics are in the model file the resume file names (lib/train/
// checkpoint.h); 1 (still read): they were in the resume file.
inline constexpr int kResumeFormatVersion = 2;

struct ResumeFile {
  int64_t step = 0;
  // Anything else the trainer needs back: RNG state (e.g. the text of a std::mt19937_64
  // streamed with <<), data order position, schedule options. Stored as one JSON string.
  nlohmann::json state = nlohmann::json::object();
  std::map<std::string, HostTensor> tensors;  // e.g. "adam.m.<param>", "adam.v.<param>"
};

void SaveResumeFile(const std::string& path, const ResumeFile& resume);
ResumeFile LoadResumeFile(const std::string& path);
ResumeFile ParseResumeFile(const std::string& bytes, const std::string& path);

// FNV-1a 64 of a byte range (the checksum used by the container).
uint64_t Fnv1a64(const void* data, size_t size, uint64_t hash = 0xcbf29ce484222325ULL);

}  // namespace silk
