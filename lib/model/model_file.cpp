#include "lib/model/model_file.h"

#include <algorithm>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <tuple>

#include "dataio/skeleton.h"
#include "lib/util/atomic_file.h"
#include "lib/util/build_info.h"
#include "lib/util/error.h"

#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "model_file.cpp writes tensor bytes by memcpy: little-endian hosts only"
#endif

namespace silk {

namespace {

using nlohmann::json;

constexpr const char* kMetadataKey = "__metadata__";
constexpr const char* kChecksumData = "checksum_data";
constexpr const char* kChecksumHeader = "checksum_header";
// Metadata keys of the checksums, present and future: the writer adds them, callers may not.
bool IsReservedChecksumKey(const std::string& key) { return key.rfind("checksum", 0) == 0; }
// safetensors' own readers refuse headers above 100 MB; so do we (also guards the allocation).
constexpr uint64_t kMaxHeaderBytes = 100u << 20;

std::string HexChecksum(uint64_t hash) {
  char text[32];
  std::snprintf(text, sizeof text, "fnv1a64:%016" PRIx64, hash);
  return text;
}

// The header checksum covers the header as nlohmann::json dumps it (keys sorted, no spaces)
// without the header checksum itself, so it does not depend on the writer's formatting.
uint64_t HeaderChecksum(json header) {
  header[kMetadataKey].erase(kChecksumHeader);
  std::string canonical = header.dump();
  return Fnv1a64(canonical.data(), canonical.size());
}

float HalfToFloat(uint16_t half) {
  int sign = (half >> 15) & 1;
  int exponent = (half >> 10) & 0x1f;
  int mantissa = half & 0x3ff;
  float magnitude;
  if (exponent == 0) {
    magnitude = std::ldexp(static_cast<float>(mantissa), -24);
  } else if (exponent == 31) {
    magnitude = mantissa ? NAN : INFINITY;
  } else {
    magnitude = std::ldexp(static_cast<float>(mantissa + 1024), exponent - 25);
  }
  return sign ? -magnitude : magnitude;
}

int DtypeSize(const std::string& dtype) {
  if (dtype == "F32") return 4;
  if (dtype == "F16") return 2;
  if (dtype == "F64") return 8;
  return 0;
}

std::string MetadataString(const std::string& path, const TensorFile& file,
                           const std::string& key) {
  auto it = file.metadata.find(key);
  if (it == file.metadata.end()) throw Error(path + ": metadata has no '" + key + "'");
  return it->second;
}

int64_t MetadataInteger(const std::string& path, const TensorFile& file, const std::string& key) {
  std::string text = MetadataString(path, file, key);
  try {
    size_t used = 0;
    long long value = std::stoll(text, &used);
    if (used == text.size()) return value;
  } catch (const std::exception&) {
  }
  throw Error(path + ": metadata '" + key + "' is '" + text + "', not an integer");
}

json MetadataJson(const std::string& path, const TensorFile& file, const std::string& key) {
  std::string text = MetadataString(path, file, key);
  try {
    return json::parse(text);
  } catch (const json::exception& e) {
    throw Error(path + ": metadata '" + key + "' is not valid JSON: " + e.what());
  }
}

std::string Describe(const json& value) { return value.is_null() ? "absent" : value.dump(); }

}  // namespace

HostTensor::HostTensor(std::vector<int64_t> tensor_shape, std::vector<float> values)
    : shape(std::move(tensor_shape)), data(std::move(values)) {}

int64_t HostTensor::element_count() const {
  int64_t count = 1;
  for (int64_t dim : shape) count *= dim;
  return count;
}

bool HostTensor::operator==(const HostTensor& other) const {
  // memcmp/memcpy on the empty data of a zero-element tensor would pass a null pointer (UB).
  return shape == other.shape && data.size() == other.data.size() &&
         (data.empty() ||
          std::memcmp(data.data(), other.data.data(), data.size() * sizeof(float)) == 0);
}

uint64_t Fnv1a64(const void* data, size_t size, uint64_t hash) {
  const auto* bytes = static_cast<const unsigned char*>(data);
  for (size_t i = 0; i < size; ++i) {
    hash ^= bytes[i];
    hash *= 0x100000001b3ULL;
  }
  return hash;
}

void SaveTensorFile(const std::string& path, const TensorFile& file) {
  WriteFileAtomically(path, FormatTensorFile(file, path));
}

std::string FormatTensorFile(const TensorFile& file, const std::string& path) {
  json header = json::object();
  std::string data;
  for (const auto& [name, tensor] : file.tensors) {
    if (name == kMetadataKey) throw Error("cannot write " + path + ": tensor name " + name);
    for (int64_t dim : tensor.shape) {
      if (dim < 0) throw Error("cannot write " + path + ": tensor '" + name + "' has shape < 0");
    }
    if (tensor.element_count() != static_cast<int64_t>(tensor.data.size())) {
      throw Error("cannot write " + path + ": tensor '" + name + "' has " +
                  std::to_string(tensor.data.size()) + " values for a shape of " +
                  std::to_string(tensor.element_count()));
    }
    size_t begin = data.size();
    if (!tensor.data.empty()) {
      data.append(reinterpret_cast<const char*>(tensor.data.data()),
                  tensor.data.size() * sizeof(float));
    }
    header[name] = {
        {"dtype", "F32"}, {"shape", tensor.shape}, {"data_offsets", {begin, data.size()}}};
  }
  json metadata = json::object();
  for (const auto& [key, value] : file.metadata) {
    if (key == "format" || key == "format_version" || IsReservedChecksumKey(key)) {
      throw Error("cannot write " + path + ": metadata key '" + key + "' is reserved");
    }
    metadata[key] = value;
  }
  metadata["format"] = file.format;
  metadata["format_version"] = std::to_string(file.format_version);
  metadata[kChecksumData] = HexChecksum(Fnv1a64(data.data(), data.size()));
  header[kMetadataKey] = metadata;
  header[kMetadataKey][kChecksumHeader] = HexChecksum(HeaderChecksum(header));

  std::string header_text = header.dump();
  header_text.append((8 - header_text.size() % 8) % 8, ' ');
  uint64_t header_length = header_text.size();
  std::string bytes(8, '\0');
  for (int i = 0; i < 8; ++i) bytes[i] = static_cast<char>((header_length >> (8 * i)) & 0xff);
  bytes += header_text;
  bytes += data;
  return bytes;
}

TensorFile LoadTensorFile(const std::string& path, const std::string& expected_format,
                          int max_version) {
  return ParseTensorFile(ReadWholeFile(path), path, expected_format, max_version);
}

TensorFile ParseTensorFile(const std::string& bytes, const std::string& path,
                           const std::string& expected_format, int max_version) {
  if (bytes.size() < 8) {
    throw Error(path + " is truncated: " + std::to_string(bytes.size()) +
                " bytes, not even the 8-byte header length");
  }
  uint64_t header_length = 0;
  for (int i = 0; i < 8; ++i) {
    header_length |= static_cast<uint64_t>(static_cast<unsigned char>(bytes[i])) << (8 * i);
  }
  if (header_length > bytes.size() - 8) {
    throw Error(path + ": header length " + std::to_string(header_length) +
                " is larger than the file (" + std::to_string(bytes.size()) +
                " bytes): the file is truncated or not a silk/safetensors file");
  }
  if (header_length == 0 || header_length > kMaxHeaderBytes) {
    throw Error(path + ": header length " + std::to_string(header_length) +
                " is not plausible: not a silk/safetensors file");
  }
  json header;
  try {
    header = json::parse(bytes.begin() + 8, bytes.begin() + 8 + header_length);
  } catch (const json::exception& e) {
    throw Error(
        path + ": header is not valid JSON (not a silk/safetensors file, or damaged): " + e.what());
  }
  if (!header.is_object()) throw Error(path + ": header is not a JSON object");
  const size_t data_begin = 8 + header_length;
  const uint64_t data_size = bytes.size() - data_begin;

  TensorFile file;
  if (header.contains(kMetadataKey)) {
    const json& metadata = header[kMetadataKey];
    if (!metadata.is_object()) throw Error(path + ": __metadata__ is not a JSON object");
    for (const auto& [key, value] : metadata.items()) {
      if (!value.is_string()) {
        throw Error(path + ": __metadata__ value of '" + key + "' is not a string");
      }
      file.metadata[key] = value.get<std::string>();
    }
  }
  auto take = [&](const std::string& key) {
    auto it = file.metadata.find(key);
    if (it == file.metadata.end()) {
      throw Error(path + ": not a " + expected_format + " file (its metadata has no '" + key +
                  "')");
    }
    std::string value = it->second;
    file.metadata.erase(it);
    return value;
  };
  file.format = take("format");
  if (file.format != expected_format) {
    throw Error(path + ": is a '" + file.format + "' file, expected '" + expected_format + "'");
  }
  std::string version_text = take("format_version");
  try {
    file.format_version = std::stoi(version_text);
  } catch (const std::exception&) {
    throw Error(path + ": format_version '" + version_text + "' is not a number");
  }
  if (file.format_version < 1 || file.format_version > max_version) {
    throw Error(path + ": " + expected_format + " format version " + version_text +
                " is not supported (this silk reads 1.." + std::to_string(max_version) + ")");
  }
  std::string data_checksum = take(kChecksumData);
  std::string header_checksum = take(kChecksumHeader);
  // Any other "checksum..." key is the writer's too (it refuses to write one): a file that has
  // one is not a file silk wrote, and could not be written back (found by fuzz_model_file).
  for (const auto& [key, value] : file.metadata) {
    if (IsReservedChecksumKey(key)) {
      throw Error(path + ": metadata key '" + Printable(key) + "' is reserved for checksums");
    }
  }

  struct Extent {
    uint64_t begin, end;
    std::string name;
  };
  std::vector<Extent> extents;
  for (const auto& [name, entry] : header.items()) {
    if (name == kMetadataKey) continue;
    const std::string what = path + ": tensor '" + name + "'";
    if (!entry.is_object() || !entry.contains("dtype") || !entry.contains("shape") ||
        !entry.contains("data_offsets")) {
      throw Error(what + " needs dtype, shape and data_offsets");
    }
    const json& dtype = entry["dtype"];
    const json& shape = entry["shape"];
    const json& offsets = entry["data_offsets"];
    int element_size = dtype.is_string() ? DtypeSize(dtype.get<std::string>()) : 0;
    if (element_size == 0) throw Error(what + " has unsupported dtype " + dtype.dump());
    if (!shape.is_array()) throw Error(what + " has a shape that is not an array");
    if (!offsets.is_array() || offsets.size() != 2 || !offsets[0].is_number_unsigned() ||
        !offsets[1].is_number_unsigned()) {
      throw Error(what + " has data_offsets that are not two non-negative integers");
    }
    uint64_t begin = offsets[0].get<uint64_t>();
    uint64_t end = offsets[1].get<uint64_t>();
    if (begin > end) throw Error(what + " has data_offsets [begin, end] with begin > end");
    if (end > data_size) {
      throw Error(path + " is truncated: tensor '" + name + "' ends at byte " +
                  std::to_string(end) + " of the tensor data, which has only " +
                  std::to_string(data_size) + " bytes");
    }
    HostTensor tensor;
    uint64_t count = 1;
    bool overflow = false;
    for (const json& dim : shape) {
      if (!dim.is_number_unsigned()) throw Error(what + " has a shape entry " + dim.dump());
      const uint64_t extent = dim.get<uint64_t>();
      // A zero-element tensor may have any other extents ([3, 0] is what the writer writes
      // for 3 empty rows), so only the product is bounded by the file, not each extent.
      // Every partial product must fit int64 (HostTensor::element_count multiplies in order).
      overflow = overflow || __builtin_mul_overflow(count, extent, &count) ||
                 count > static_cast<uint64_t>(INT64_MAX) ||
                 extent > static_cast<uint64_t>(INT64_MAX);
      tensor.shape.push_back(static_cast<int64_t>(extent));
    }
    if (overflow || count > data_size) {
      throw Error(what + " has shape " + shape.dump() + " larger than the file");
    }
    if (count * element_size != end - begin) {
      throw Error(what + " has shape " + shape.dump() + " of " + dtype.get<std::string>() + " (" +
                  std::to_string(count * element_size) + " bytes) but data_offsets span " +
                  std::to_string(end - begin) + " bytes");
    }
    tensor.data.resize(count);
    const char* source = bytes.data() + data_begin + begin;
    if (count == 0) {
      // nothing to copy (and tensor.data.data() may be null)
    } else if (element_size == 4) {
      std::memcpy(tensor.data.data(), source, count * 4);
    } else if (element_size == 2) {
      for (uint64_t i = 0; i < count; ++i) {
        uint16_t half;
        std::memcpy(&half, source + 2 * i, 2);
        tensor.data[i] = HalfToFloat(half);
      }
    } else {
      for (uint64_t i = 0; i < count; ++i) {
        double value;
        std::memcpy(&value, source + 8 * i, 8);
        tensor.data[i] = static_cast<float>(value);
      }
    }
    extents.push_back({begin, end, name});
    file.tensors.emplace(name, std::move(tensor));
  }
  std::sort(extents.begin(), extents.end(), [](const Extent& a, const Extent& b) {
    return std::tie(a.begin, a.end) < std::tie(b.begin, b.end);
  });
  uint64_t covered = 0;
  for (size_t i = 0; i < extents.size(); ++i) {
    if (extents[i].begin < covered) {
      throw Error(path + ": tensor '" + extents[i].name + "' overlaps tensor '" +
                  extents[i - 1].name + "'");
    }
    if (extents[i].begin > covered) {
      throw Error(path + ": " + std::to_string(extents[i].begin - covered) +
                  " unused bytes before tensor '" + extents[i].name + "' (offsets not contiguous)");
    }
    covered = extents[i].end;
  }
  if (covered != data_size) {
    throw Error(path + ": " + std::to_string(data_size - covered) +
                " bytes after the last tensor: the file was modified or damaged");
  }
#ifndef FUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION
  if (HexChecksum(Fnv1a64(bytes.data() + data_begin, data_size)) != data_checksum) {
    throw Error(path + ": tensor data checksum mismatch: the file was modified or damaged");
  }
  if (HexChecksum(HeaderChecksum(header)) != header_checksum) {
    throw Error(path + ": header checksum mismatch: the file was modified or damaged");
  }
#else
  (void)data_checksum;
  (void)header_checksum;
#endif
  return file;
}

void SaveModelFile(const std::string& path, const ModelFile& model) {
  const ModelMetadata& meta = model.meta;
  TensorFile file;
  file.format = kModelFormat;
  file.format_version = kModelFormatVersion;
  file.metadata["preset"] = meta.config.preset;
  meta.config.ForEachSize(
      [&](const char* name, int value) { file.metadata[name] = std::to_string(value); });
  file.metadata["skeleton"] = meta.skeleton.dump();
  file.metadata["feature_layout"] = meta.feature_layout.dump();
  file.metadata["training_step"] = std::to_string(meta.training_step);
  file.metadata["training_options"] = meta.training_options.dump();
  if (!meta.fill_options.empty()) file.metadata["fill_options"] = meta.fill_options.dump();
  file.metadata["silk_version"] = SilkVersion();
  file.metadata["silk_commit"] = SilkGitCommit();
  file.tensors = model.tensors;
  SaveTensorFile(path, file);
}

ModelFile LoadModelFile(const std::string& path) {
  return ParseModelFile(ReadWholeFile(path), path);
}

ModelFile ParseModelFile(const std::string& bytes, const std::string& path) {
  TensorFile file = ParseTensorFile(bytes, path, kModelFormat, kModelFormatVersion);
  ModelFile model;
  ModelMetadata& meta = model.meta;
  meta.config.preset = MetadataString(path, file, "preset");
  auto size = [&](const char* key) {
    int64_t value = MetadataInteger(path, file, key);
    if (value <= 0 || value > (1 << 24)) {
      throw Error(path + ": metadata '" + key + "' = " + std::to_string(value) +
                  " is not a valid size");
    }
    return static_cast<int>(value);
  };
  meta.config.ForEachSize([&](const char* name, int& value) { value = size(name); });
  meta.training_step = MetadataInteger(path, file, "training_step");
  meta.skeleton = MetadataJson(path, file, "skeleton");
  meta.feature_layout = MetadataJson(path, file, "feature_layout");
  meta.training_options = MetadataJson(path, file, "training_options");
  if (file.metadata.count("fill_options")) {
    meta.fill_options = MetadataJson(path, file, "fill_options");
    if (!meta.fill_options.is_object())
      throw Error(path + ": metadata 'fill_options' is not an object");
  }
  // Optional: files written before silk recorded its version have neither.
  if (file.metadata.count("silk_version")) meta.silk_version = file.metadata.at("silk_version");
  if (file.metadata.count("silk_commit")) meta.silk_commit = file.metadata.at("silk_commit");
  if (!meta.skeleton.is_object()) throw Error(path + ": metadata 'skeleton' is not an object");
  if (!meta.feature_layout.is_object()) {
    throw Error(path + ": metadata 'feature_layout' is not an object");
  }
  auto check_norm = [&](const char* name, int length) {
    auto it = file.tensors.find(name);
    if (it == file.tensors.end()) throw Error(path + ": has no tensor '" + name + "'");
    if (it->second.shape != std::vector<int64_t>{length}) {
      throw Error(path + ": tensor '" + name + "' should have shape [" + std::to_string(length) +
                  "]");
    }
  };
  check_norm(kNormInputMean, meta.config.d_in);
  check_norm(kNormInputStd, meta.config.d_in);
  check_norm(kNormOutputMean, meta.config.d_out);
  check_norm(kNormOutputStd, meta.config.d_out);
  model.tensors = std::move(file.tensors);
  return model;
}

namespace {

// The joint tree of a skeleton's JSON (lib/windows/layout.h SkeletonJson): names ("?" where
// absent) and parents (-2 where not an integer), all CheckCompatible compares.
Skeleton JointTreeOfJson(const json& skeleton) {
  Skeleton tree;
  if (!skeleton.is_object() || !skeleton.contains("joints") || !skeleton["joints"].is_array())
    return tree;
  for (const json& entry : skeleton["joints"]) {
    Joint joint;
    joint.name = entry.is_object() && entry.contains("name") && entry["name"].is_string()
                     ? entry["name"].get<std::string>()
                     : std::string("?");
    joint.parent = entry.is_object() && entry.contains("parent") &&
                           entry["parent"].is_number_integer()
                       ? entry["parent"].get<int>()
                       : -2;
    tree.joints.push_back(joint);
  }
  return tree;
}

}  // namespace

void CheckCompatible(const ModelMetadata& meta, const nlohmann::json& skeleton,
                     const nlohmann::json& feature_layout, const std::string& what,
                     const std::string& other) {
  const std::string mismatch =
      SkeletonMismatch(what, JointTreeOfJson(skeleton), other, JointTreeOfJson(meta.skeleton));
  if (!mismatch.empty()) throw Error(mismatch);
  json model_layout = meta.feature_layout.is_object() ? meta.feature_layout : json::object();
  json input_layout = feature_layout.is_object() ? feature_layout : json::object();
  json keys = json::object();  // sorted union of both key sets
  for (const auto& item : model_layout.items()) keys[item.key()] = true;
  for (const auto& item : input_layout.items()) keys[item.key()] = true;
  for (const auto& item : keys.items()) {
    const std::string& key = item.key();
    json model_value = model_layout.contains(key) ? model_layout[key] : json();
    json input_value = input_layout.contains(key) ? input_layout[key] : json();
    if (model_value != input_value) {
      throw Error(what + ": another feature layout than " + other + ": '" + key + "' is " +
                  Describe(input_value) + " instead of " + Describe(model_value));
    }
  }
}

void SaveResumeFile(const std::string& path, const ResumeFile& resume) {
  TensorFile file;
  file.format = kResumeFormat;
  file.format_version = kResumeFormatVersion;
  file.metadata["step"] = std::to_string(resume.step);
  file.metadata["state"] = resume.state.dump();
  file.tensors = resume.tensors;
  SaveTensorFile(path, file);
}

ResumeFile LoadResumeFile(const std::string& path) {
  return ParseResumeFile(ReadWholeFile(path), path);
}

ResumeFile ParseResumeFile(const std::string& bytes, const std::string& path) {
  TensorFile file = ParseTensorFile(bytes, path, kResumeFormat, kResumeFormatVersion);
  ResumeFile resume;
  resume.step = MetadataInteger(path, file, "step");
  resume.state = MetadataJson(path, file, "state");
  resume.tensors = std::move(file.tensors);
  return resume;
}

}  // namespace silk
