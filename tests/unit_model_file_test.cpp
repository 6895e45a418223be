#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>

#include "lib/model/model_file.h"
#include "lib/model/model_io.h"
#include "lib/util/atomic_file.h"
#include "lib/util/error.h"
#include "lib/util/sha256.h"
#include "tests/test_util.h"

namespace silk {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

fs::path FreshDir(const std::string& name) { return test::FreshTestDir("model_file_" + name); }

json TwoJointSkeleton() {
  return {{"joints",
           {{{"name", "Hips"}, {"parent", -1}, {"offset", {0, 90, 0}}},
            {{"name", "LeftFoot"}, {"parent", 0}, {"offset", {10, -80, 0}}}}}};
}

ModelFile SampleModel() {
  ModelFile model;
  model.meta.config = test::SmallModelSizes();
  model.meta.skeleton = TwoJointSkeleton();
  model.meta.feature_layout = {{"pelvis", 0}, {"forward_axis", 2}, {"velocity", "input"}};
  model.meta.training_step = 12345;
  model.meta.training_options = {{"lr_factor", 0.5}, {"warmup", 1000}};
  float nan_with_payload;
  uint32_t bits = 0x7fc01234u;
  std::memcpy(&nan_with_payload, &bits, 4);
  model.tensors["input.weight"] =
      HostTensor({4, 3}, {1.f, -0.f, 1e-40f, 3.f, std::numeric_limits<float>::max(),
                          nan_with_payload, -7.25f, 8.f, 9.f, 10.f, 11.f, 0.1f});
  model.tensors["input.bias"] = HostTensor({4}, {0.5f, 0.25f, 0.125f, -1.f});
  model.tensors["empty"] = HostTensor({0, 3}, {});
  model.tensors["scalar"] = HostTensor({}, {42.f});
  model.tensors[kNormInputMean] = HostTensor({3}, {1.f, 2.f, 3.f});
  model.tensors[kNormInputStd] = HostTensor({3}, {1.f, 1.f, 0.5f});
  model.tensors[kNormOutputMean] = HostTensor({2}, {0.f, -1.f});
  model.tensors[kNormOutputStd] = HostTensor({2}, {2.f, 3.f});
  return model;
}

std::string Bytes(const fs::path& file) { return ReadWholeFile(file.string()); }

void Overwrite(const fs::path& file, const std::string& bytes) {
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  out << bytes;
}

std::string LoadError(const fs::path& file) {
  try {
    LoadModelFile(file.string());
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

uint64_t HeaderLength(const std::string& bytes) {
  uint64_t length = 0;
  for (int i = 0; i < 8; ++i) length |= uint64_t(static_cast<unsigned char>(bytes[i])) << (8 * i);
  return length;
}

// Builds a container by hand, following docs/model-file.md, with the given tensor entries.
std::string HandMadeFile(json header, const std::string& data) {
  char hex[32];
  std::snprintf(hex, sizeof hex, "fnv1a64:%016llx",
                static_cast<unsigned long long>(Fnv1a64(data.data(), data.size())));
  header["__metadata__"]["checksum_data"] = hex;
  std::string canonical = header.dump();
  std::snprintf(hex, sizeof hex, "fnv1a64:%016llx",
                static_cast<unsigned long long>(Fnv1a64(canonical.data(), canonical.size())));
  header["__metadata__"]["checksum_header"] = hex;
  std::string text = header.dump(2);  // any formatting is fine: the checksum is canonical
  text.append((8 - text.size() % 8) % 8, ' ');
  std::string bytes(8, '\0');
  for (int i = 0; i < 8; ++i) bytes[i] = static_cast<char>((text.size() >> (8 * i)) & 0xff);
  return bytes + text + data;
}

TEST(ModelFile, RoundTripIsBitIdentical) {
  fs::path dir = FreshDir("round_trip");
  fs::path file = dir / "model.silk";
  ModelFile model = SampleModel();
  SaveModelFile(file.string(), model);
  ModelFile loaded = LoadModelFile(file.string());
  EXPECT_EQ(loaded.meta.config.preset, "tiny");
  EXPECT_EQ(loaded.meta.config.d_model, 4);
  EXPECT_EQ(loaded.meta.config.layers, 1);
  EXPECT_EQ(loaded.meta.config.heads, 2);
  EXPECT_EQ(loaded.meta.config.d_ff, 8);
  EXPECT_EQ(loaded.meta.config.d_in, 3);
  EXPECT_EQ(loaded.meta.config.d_out, 2);
  EXPECT_EQ(loaded.meta.training_step, 12345);
  EXPECT_EQ(loaded.meta.skeleton, model.meta.skeleton);
  EXPECT_EQ(loaded.meta.feature_layout, model.meta.feature_layout);
  EXPECT_EQ(loaded.meta.training_options, model.meta.training_options);
  ASSERT_EQ(loaded.tensors.size(), model.tensors.size());
  for (const auto& [name, tensor] : model.tensors) {
    ASSERT_TRUE(loaded.tensors.count(name)) << name;
    EXPECT_TRUE(loaded.tensors.at(name) == tensor) << name;
  }
  // Saving what was loaded gives the same bytes.
  SaveModelFile((dir / "again.silk").string(), loaded);
  EXPECT_EQ(Bytes(file), Bytes(dir / "again.silk"));
}

// A minimal reader that knows only the safetensors layout, not silk's code.
TEST(ModelFile, LayoutIsStandardSafetensors) {
  fs::path dir = FreshDir("layout");
  fs::path file = dir / "model.silk";
  ModelFile model = SampleModel();
  SaveModelFile(file.string(), model);
  std::string bytes = Bytes(file);
  ASSERT_GE(bytes.size(), 8u);
  uint64_t n = HeaderLength(bytes);
  ASSERT_LE(8 + n, bytes.size());
  EXPECT_EQ(n % 8, 0u);
  EXPECT_EQ(bytes[8], '{');
  json header = json::parse(bytes.substr(8, n));
  const size_t buffer_size = bytes.size() - 8 - n;
  ASSERT_TRUE(header["__metadata__"].is_object());
  for (const auto& [key, value] : header["__metadata__"].items()) {
    EXPECT_TRUE(value.is_string()) << key;
  }
  EXPECT_EQ(header["__metadata__"]["format"], "silk-model");
  EXPECT_EQ(header["__metadata__"]["format_version"], "1");
  EXPECT_EQ(json::parse(header["__metadata__"]["skeleton"].get<std::string>()), TwoJointSkeleton());
  size_t tensors = 0;
  size_t total = 0;
  for (const auto& [name, entry] : header.items()) {
    if (name == "__metadata__") continue;
    ++tensors;
    EXPECT_EQ(entry["dtype"], "F32");
    size_t begin = entry["data_offsets"][0], end = entry["data_offsets"][1];
    ASSERT_LE(begin, end);
    ASSERT_LE(end, buffer_size);
    size_t count = 1;
    for (size_t dim : entry["shape"]) count *= dim;
    ASSERT_EQ(count * 4, end - begin) << name;
    total += end - begin;
    const HostTensor& expected = model.tensors.at(name);
    EXPECT_EQ(entry["shape"].get<std::vector<int64_t>>(), expected.shape);
    if (count == 0) continue;  // no bytes; memcpy/memcmp of null pointers would be UB
    std::vector<float> values(count);
    std::memcpy(values.data(), bytes.data() + 8 + n + begin, count * 4);
    EXPECT_EQ(std::memcmp(values.data(), expected.data.data(), count * 4), 0) << name;
  }
  EXPECT_EQ(tensors, model.tensors.size());
  EXPECT_EQ(total, buffer_size);  // contiguous, no holes
  EXPECT_TRUE(header.contains("norm.input_std"));
}

TEST(ModelFile, TruncatedFileIsRefused) {
  fs::path dir = FreshDir("truncated");
  fs::path file = dir / "model.silk";
  SaveModelFile(file.string(), SampleModel());
  std::string bytes = Bytes(file);
  Overwrite(file, bytes.substr(0, bytes.size() - 6));
  std::string message = LoadError(file);
  EXPECT_NE(message.find(file.string()), std::string::npos) << message;
  EXPECT_NE(message.find("is truncated"), std::string::npos) << message;

  Overwrite(file, bytes.substr(0, 5));
  message = LoadError(file);
  EXPECT_NE(message.find("is truncated"), std::string::npos) << message;
}

TEST(ModelFile, FlippedTensorByteIsRefusedByChecksum) {
  fs::path dir = FreshDir("flipped");
  fs::path file = dir / "model.silk";
  SaveModelFile(file.string(), SampleModel());
  std::string bytes = Bytes(file);
  bytes[bytes.size() - 3] ^= 0x10;
  Overwrite(file, bytes);
  std::string message = LoadError(file);
  EXPECT_NE(message.find(file.string()), std::string::npos) << message;
  EXPECT_NE(message.find("checksum mismatch: the file was modified or damaged"), std::string::npos)
      << message;
}

TEST(ModelFile, EditedHeaderIsRefused) {
  fs::path dir = FreshDir("edited");
  fs::path file = dir / "model.silk";
  SaveModelFile(file.string(), SampleModel());
  const std::string bytes = Bytes(file);

  // Same length, still valid JSON, different meaning: only the header checksum can tell.
  std::string edited = bytes;
  size_t at = edited.find("\"tiny\"");
  ASSERT_NE(at, std::string::npos);
  edited.replace(at, 6, "\"huge\"");
  Overwrite(file, edited);
  std::string message = LoadError(file);
  EXPECT_NE(message.find("header checksum mismatch"), std::string::npos) << message;

  // A shape that no longer matches the byte length.
  edited = bytes;
  at = edited.find("\"shape\":[4,3]");
  ASSERT_NE(at, std::string::npos);
  edited.replace(at, 13, "\"shape\":[4,4]");
  Overwrite(file, edited);
  message = LoadError(file);
  EXPECT_NE(message.find("tensor 'input.weight' has shape [4,4]"), std::string::npos) << message;

  // Broken JSON.
  edited = bytes;
  edited[8] = '[';
  Overwrite(file, edited);
  message = LoadError(file);
  EXPECT_NE(message.find("header is not valid JSON"), std::string::npos) << message;

  // A different format name.
  edited = bytes;
  at = edited.find("\"silk-model\"");
  ASSERT_NE(at, std::string::npos);
  edited.replace(at, 12, "\"silk-other\"");
  Overwrite(file, edited);
  message = LoadError(file);
  EXPECT_NE(message.find("is a 'silk-other' file, expected 'silk-model'"), std::string::npos)
      << message;
}

TEST(ModelFile, HeaderLengthLargerThanFileIsRefused) {
  fs::path dir = FreshDir("header_length");
  fs::path file = dir / "model.silk";
  SaveModelFile(file.string(), SampleModel());
  std::string bytes = Bytes(file);
  uint64_t huge = bytes.size();
  for (int i = 0; i < 8; ++i) bytes[i] = static_cast<char>((huge >> (8 * i)) & 0xff);
  Overwrite(file, bytes);
  std::string message = LoadError(file);
  EXPECT_NE(message.find("header length " + std::to_string(huge) + " is larger than the file"),
            std::string::npos)
      << message;
}

TEST(ModelFile, HandMadeFilesWithOverlapsOrHolesAreRefused) {
  fs::path dir = FreshDir("hand_made");
  fs::path file = dir / "x.silk";
  json meta = {{"format", "silk-resume"}, {"format_version", "1"}, {"step", "3"}, {"state", "{}"}};
  std::string data(16, '\0');
  json overlap = {{"__metadata__", meta},
                  {"a", {{"dtype", "F32"}, {"shape", {3}}, {"data_offsets", {0, 12}}}},
                  {"b", {{"dtype", "F32"}, {"shape", {2}}, {"data_offsets", {8, 16}}}}};
  Overwrite(file, HandMadeFile(overlap, data));
  try {
    LoadResumeFile(file.string());
    FAIL() << "overlap accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("tensor 'b' overlaps tensor 'a'"), std::string::npos)
        << e.what();
  }
  json hole = {{"__metadata__", meta},
               {"a", {{"dtype", "F32"}, {"shape", {1}}, {"data_offsets", {0, 4}}}},
               {"b", {{"dtype", "F32"}, {"shape", {2}}, {"data_offsets", {8, 16}}}}};
  Overwrite(file, HandMadeFile(hole, data));
  try {
    LoadResumeFile(file.string());
    FAIL() << "hole accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("4 unused bytes before tensor 'b'"), std::string::npos)
        << e.what();
  }
  json bad_dtype = {{"__metadata__", meta},
                    {"a", {{"dtype", "I8"}, {"shape", {16}}, {"data_offsets", {0, 16}}}}};
  Overwrite(file, HandMadeFile(bad_dtype, data));
  try {
    LoadResumeFile(file.string());
    FAIL() << "I8 accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("unsupported dtype \"I8\""), std::string::npos)
        << e.what();
  }
}

// The metadata of a hand-made resume file at step 7 with trainer state `state`.
json ResumeMetadata(const std::string& state) {
  return {{"format", "silk-resume"}, {"format_version", "1"}, {"step", "7"}, {"state", state}};
}

TEST(ModelFile, ReadsF16AndF64WrittenByOtherTools) {
  fs::path dir = FreshDir("dtypes");
  fs::path file = dir / "x.silk";
  json meta = ResumeMetadata("{\"rng\":\"1 2 3\"}");
  // F16: 1.0 = 0x3c00, -2.0 = 0xc000, 65504 = 0x7bff, smallest subnormal 0x0001 = 2^-24.
  uint16_t halves[4] = {0x3c00, 0xc000, 0x7bff, 0x0001};
  double doubles[2] = {0.1, -3.5};
  std::string data(reinterpret_cast<const char*>(halves), 8);
  data.append(reinterpret_cast<const char*>(doubles), 16);
  json header = {{"__metadata__", meta},
                 {"h", {{"dtype", "F16"}, {"shape", {2, 2}}, {"data_offsets", {0, 8}}}},
                 {"d", {{"dtype", "F64"}, {"shape", {2}}, {"data_offsets", {8, 24}}}}};
  Overwrite(file, HandMadeFile(header, data));
  ResumeFile resume = LoadResumeFile(file.string());
  EXPECT_EQ(resume.step, 7);
  EXPECT_EQ(resume.state["rng"], "1 2 3");
  const HostTensor& h = resume.tensors.at("h");
  EXPECT_EQ(h.shape, (std::vector<int64_t>{2, 2}));
  EXPECT_EQ(h.data, (std::vector<float>{1.f, -2.f, 65504.f, std::ldexp(1.f, -24)}));
  EXPECT_EQ(resume.tensors.at("d").data, (std::vector<float>{0.1f, -3.5f}));
}

// Found by fuzz_model_file: a file with valid checksums and one more "checksum..." metadata
// key was read, but the writer refuses that key, so it could not be written back.
TEST(ModelFile, OtherChecksumKeysAreRefusedAsTheWriterRefusesThem) {
  fs::path dir = FreshDir("checksum_key");
  fs::path file = dir / "x.silk";
  json meta = ResumeMetadata("{}");
  meta["checksum_heade&"] = "x";
  float value = 1.0f;
  json header = {{"__metadata__", meta},
                 {"t", {{"dtype", "F32"}, {"shape", {1}}, {"data_offsets", {0, 4}}}}};
  Overwrite(file, HandMadeFile(header, std::string(reinterpret_cast<const char*>(&value), 4)));
  std::string message = "(no error)";
  try {
    LoadResumeFile(file.string());
  } catch (const Error& e) {
    message = e.what();
  }
  EXPECT_NE(message.find("metadata key 'checksum_heade&' is reserved for checksums"),
            std::string::npos)
      << message;
}

TEST(ModelFile, AtomicWriteLeavesNoTemporaryFiles) {
  fs::path dir = FreshDir("atomic");
  fs::path file = dir / "model.silk";
  SaveModelFile(file.string(), SampleModel());
  SaveModelFile(file.string(), SampleModel());  // replace an existing file
  std::vector<std::string> names;
  for (const auto& entry : fs::directory_iterator(dir)) names.push_back(entry.path().filename());
  EXPECT_EQ(names, std::vector<std::string>{"model.silk"});

  // A failed save (inconsistent tensor) leaves the previous file intact and no temporary.
  std::string before = Bytes(file);
  ModelFile bad = SampleModel();
  bad.tensors["input.bias"].data.push_back(1.f);
  EXPECT_THROW(SaveModelFile(file.string(), bad), Error);
  EXPECT_THROW(SaveModelFile((dir / "missing" / "m.silk").string(), SampleModel()), Error);
  names.clear();
  for (const auto& entry : fs::directory_iterator(dir)) names.push_back(entry.path().filename());
  EXPECT_EQ(names, std::vector<std::string>{"model.silk"});
  EXPECT_EQ(Bytes(file), before);
}

TEST(ModelFile, MissingNormalisationTensorIsRefused) {
  fs::path dir = FreshDir("norm");
  fs::path file = dir / "model.silk";
  ModelFile model = SampleModel();
  model.tensors.erase(kNormOutputStd);
  SaveModelFile(file.string(), model);
  EXPECT_NE(LoadError(file).find("has no tensor 'norm.output_std'"), std::string::npos);
  model = SampleModel();
  model.tensors[kNormInputMean] = HostTensor({2}, {0.f, 0.f});
  SaveModelFile(file.string(), model);
  EXPECT_NE(LoadError(file).find("'norm.input_mean' should have shape [3]"), std::string::npos);
}

TEST(ResumeFile, RoundTripAndFormatIsChecked) {
  fs::path dir = FreshDir("resume");
  fs::path file = dir / "train.resume";
  ResumeFile resume;
  resume.step = 987654321012LL;
  resume.state = {
      {"rng", "123 456 789"}, {"epoch", 3}, {"position", 17}, {"seed", 18446744073709551615ULL}};
  resume.tensors["adam.m.input.weight"] = HostTensor({2, 2}, {1e-9f, -2.f, 3.f, 4.f});
  resume.tensors["adam.v.input.weight"] = HostTensor({2, 2}, {5.f, 6.f, 7.f, 8.f});
  SaveResumeFile(file.string(), resume);
  ResumeFile loaded = LoadResumeFile(file.string());
  EXPECT_EQ(loaded.step, resume.step);
  EXPECT_EQ(loaded.state, resume.state);
  EXPECT_EQ(loaded.state["seed"].get<uint64_t>(), 18446744073709551615ULL);
  EXPECT_TRUE(loaded.tensors.at("adam.m.input.weight") == resume.tensors.at("adam.m.input.weight"));
  EXPECT_TRUE(loaded.tensors.at("adam.v.input.weight") == resume.tensors.at("adam.v.input.weight"));
  // A resume file is not a model, and the other way round.
  EXPECT_NE(LoadError(file).find("is a 'silk-resume' file, expected 'silk-model'"),
            std::string::npos);
  fs::path model_file = dir / "model.silk";
  SaveModelFile(model_file.string(), SampleModel());
  EXPECT_THROW(LoadResumeFile(model_file.string()), Error);
}

TEST(CheckCompatible, NamesTheFirstDifference) {
  ModelMetadata meta = SampleModel().meta;
  EXPECT_NO_THROW(CheckCompatible(meta, meta.skeleton, meta.feature_layout));

  auto message = [&](const json& skeleton, const json& layout) {
    try {
      CheckCompatible(meta, skeleton, layout);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  json three = TwoJointSkeleton();
  three["joints"].push_back({{"name", "Toe"}, {"parent", 1}});
  EXPECT_EQ(message(three, meta.feature_layout),
            "the input: another skeleton than the model's: 3 joints instead of 2");

  json renamed = TwoJointSkeleton();
  renamed["joints"][1]["name"] = "Foot_L";
  EXPECT_EQ(message(renamed, meta.feature_layout),
            "the input: another skeleton than the model's: joint 1 is 'Foot_L' instead of "
            "'LeftFoot'");

  json reparented = TwoJointSkeleton();
  reparented["joints"][1]["parent"] = -1;
  EXPECT_EQ(message(reparented, meta.feature_layout),
            "the input: another skeleton than the model's: joint 1 'LeftFoot' has parent -1 "
            "instead of 0");

  // The caller names both sides.
  try {
    CheckCompatible(meta, renamed, meta.feature_layout, "b.safetensors", "a.safetensors");
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "b.safetensors: another skeleton than a.safetensors: joint 1 is "
                           "'Foot_L' instead of 'LeftFoot'");
  }

  // Bone lengths differ between actors: not a reason to refuse.
  json longer = TwoJointSkeleton();
  longer["joints"][1]["offset"] = {12, -85, 0};
  EXPECT_EQ(message(longer, meta.feature_layout), "(no error)");

  json layout = meta.feature_layout;
  layout["forward_axis"] = 0;
  EXPECT_EQ(message(meta.skeleton, layout),
            "the input: another feature layout than the model's: 'forward_axis' is 0 instead of "
            "2");
  layout = meta.feature_layout;
  layout.erase("velocity");
  EXPECT_EQ(message(meta.skeleton, layout),
            "the input: another feature layout than the model's: 'velocity' is absent instead of "
            "\"input\"");
}

}  // namespace
}  // namespace silk

namespace silk {
namespace {

TEST(ModelFileInitFrom, APathBecomesItsFileNameWithItsChecksumWhenTheFileIsThere) {
  const fs::path dir = FreshDir("init_from");
  const fs::path start = dir / "start.safetensors";
  WriteFileAtomically(start.string(), "the bytes of a model");
  nlohmann::json options = {{"init_from", start.string()}, {"init_from_step", 7}};
  NameInitFromByFile(&options);
  EXPECT_EQ(options.at("init_from"), "start.safetensors");
  EXPECT_EQ(options.at("init_from_sha256"), Sha256Hex(std::string("the bytes of a model")));
  EXPECT_EQ(options.at("init_from_step"), 7);
  // A file name stays as it is; a path to a file no longer there loses its folder only.
  nlohmann::json named = {{"init_from", "start.safetensors"}};
  NameInitFromByFile(&named);
  EXPECT_EQ(named, (nlohmann::json{{"init_from", "start.safetensors"}}));
  nlohmann::json gone = {{"init_from", "/nowhere/run/step9.safetensors"}};
  NameInitFromByFile(&gone);
  EXPECT_EQ(gone, (nlohmann::json{{"init_from", "step9.safetensors"}}));
  // A recorded checksum is kept.
  nlohmann::json kept = {{"init_from", start.string()}, {"init_from_sha256", "abc"}};
  NameInitFromByFile(&kept);
  EXPECT_EQ(kept.at("init_from_sha256"), "abc");
  nlohmann::json none = nlohmann::json::object();
  NameInitFromByFile(&none);
  EXPECT_TRUE(none.empty());
}

}  // namespace
}  // namespace silk
