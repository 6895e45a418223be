#include "dataio/feature_stream.h"

#include <cmath>
#include <cstring>
#include <istream>
#include <nlohmann/json.hpp>
#include <ostream>
#include <sstream>

#include "lib/util/atomic_file.h"
#include "lib/util/error.h"

namespace silk {

namespace {

using nlohmann::json;

constexpr uint32_t kMaxHeaderBytes = 64u << 20;
constexpr const char* kFormatName = "silk feature stream";

void PutU32(std::string* out, uint32_t v) {
  for (int i = 0; i < 4; ++i) out->push_back(static_cast<char>((v >> (8 * i)) & 0xffu));
}

uint32_t GetU32(const char* bytes) {
  uint32_t v = 0;
  for (int i = 0; i < 4; ++i)
    v |= static_cast<uint32_t>(static_cast<unsigned char>(bytes[i])) << (8 * i);
  return v;
}

void PutF32(std::string* out, double value) {
  float f = static_cast<float>(value);
  uint32_t bits;
  std::memcpy(&bits, &f, 4);
  PutU32(out, bits);
}

double GetF32(const char* bytes) {
  uint32_t bits = GetU32(bytes);
  float f;
  std::memcpy(&f, &bits, 4);
  return f;
}

Channel ChannelOfName(const std::string& name, const std::string& where) {
  Channel c;
  if (name.size() == 9 && (name[0] == 'X' || name[0] == 'Y' || name[0] == 'Z')) {
    c.axis = name[0] - 'X';
    if (name.substr(1) == "rotation") {
      c.is_rotation = true;
      return c;
    }
    if (name.substr(1) == "position") return c;
  }
  throw Error(where + ": unknown channel '" + name + "'");
}

json LayoutJson(int joints) {
  json parts = json::array();
  parts.push_back({{"name", "trajectory_position_xz"}, {"offset", 0}, {"size", 2}});
  parts.push_back({{"name", "trajectory_orientation_cos_sin"}, {"offset", 2}, {"size", 2}});
  parts.push_back({{"name", "joint_positions_root_space"}, {"offset", 4}, {"size", 3 * joints}});
  parts.push_back({{"name", "joint_rotations_root_space_6d"},
                   {"offset", PoseRotationOffset(joints)},
                   {"size", 6 * joints}});
  return {{"joints", joints},
          {"pose_size", PoseSize(joints)},
          {"value_type", "float32le"},
          {"up_axis", "+Y"},
          {"parts", parts}};
}

Vec3 Vec3OfJson(const json& j, const std::string& where) {
  if (!j.is_array() || j.size() != 3) throw Error(where + " must be an array of 3 numbers");
  Vec3 v;
  for (int k = 0; k < 3; ++k) {
    if (!j[k].is_number()) throw Error(where + " must be an array of 3 numbers");
    v[k] = j[k].get<double>();
  }
  return v;
}

json JsonOfVec3(const Vec3& v) { return json::array({v.x(), v.y(), v.z()}); }

}  // namespace

std::string FeatureStreamHeaderJson(const FeatureStreamHeader& header) {
  const Skeleton& skeleton = header.skeleton;
  CheckUtf8Names(skeleton, "feature stream header");
  json joints = json::array();
  for (int j = 0; j < skeleton.joint_count(); ++j) {
    const Joint& joint = skeleton.joints[j];
    json channels = json::array();
    for (const Channel& c : joint.channels) channels.push_back(ChannelName(c));
    json entry = {{"name", joint.name},
                  {"parent", joint.parent},
                  {"offset", JsonOfVec3(joint.offset)},
                  {"channels", channels}};
    entry["end_site"] = joint.end_site ? JsonOfVec3(*joint.end_site) : json(nullptr);
    joints.push_back(entry);
  }
  const int count = skeleton.joint_count();
  json j = {{"format", kFormatName},
            {"frame_time", header.frame_time},
            {"frame_count", header.frame_count},
            {"skeleton", {{"joints", joints}}},
            {"rig",
             {{"pelvis", header.rig.pelvis},
              {"pelvis_name", header.rig.pelvis >= 0 && header.rig.pelvis < count
                                  ? skeleton.joints[header.rig.pelvis].name
                                  : std::string()},
              {"forward_axis", FormatForwardAxis(header.rig.forward)}}},
            {"layout", LayoutJson(count)}};
  return j.dump();
}

FeatureStreamHeader FeatureStreamHeaderOfJson(const std::string& text,
                                              const std::string& source_name) {
  const std::string where = source_name + ": feature stream header";
  json j;
  try {
    j = json::parse(text);
  } catch (const json::exception& e) {
    throw Error(where + " is not valid JSON (" + e.what() + ")");
  }
  FeatureStreamHeader header;
  try {
    if (j.value("format", std::string()) != kFormatName) {
      throw Error(where + ": \"format\" is not \"" + kFormatName + "\"");
    }
    header.frame_time = j.at("frame_time").get<double>();
    if (!(header.frame_time > 0.0) || !std::isfinite(header.frame_time)) {
      throw Error(where + ": frame_time must be a positive number");
    }
    header.frame_count = j.at("frame_count").get<int>();
    if (header.frame_count < -1) throw Error(where + ": frame_count must be -1 or more");
    const json& joints = j.at("skeleton").at("joints");
    if (!joints.is_array() || joints.empty()) throw Error(where + ": skeleton has no joints");
    for (size_t i = 0; i < joints.size(); ++i) {
      const json& e = joints[i];
      const std::string at = where + ": joint " + std::to_string(i);
      Joint joint;
      joint.name = e.at("name").get<std::string>();
      joint.parent = e.at("parent").get<int>();
      joint.offset = Vec3OfJson(e.at("offset"), at + " offset");
      for (const json& c : e.at("channels")) {
        joint.channels.push_back(ChannelOfName(c.get<std::string>(), at));
      }
      if (e.contains("end_site") && !e["end_site"].is_null()) {
        joint.end_site = Vec3OfJson(e["end_site"], at + " end_site");
      }
      header.skeleton.joints.push_back(joint);
    }
    // The BVH reader's rules: a stream's skeleton must survive feat2bvh.
    ValidateSkeleton(header.skeleton, where);
    const int count = header.skeleton.joint_count();
    const json& rig = j.at("rig");
    header.rig.pelvis = rig.at("pelvis").get<int>();
    if (header.rig.pelvis < 0 || header.rig.pelvis >= count) {
      throw Error(where + ": rig pelvis " + std::to_string(header.rig.pelvis) + " is not a joint");
    }
    header.rig.forward = ParseForwardAxis(rig.at("forward_axis").get<std::string>());
    if (j.at("layout") != LayoutJson(count)) {
      throw Error(where + ": layout is not the version-1 pose layout for " + std::to_string(count) +
                  " joints (9J+4 = " + std::to_string(PoseSize(count)) +
                  " float32: trajectory xz, cos/sin, positions, 6D)");
    }
  } catch (const json::exception& e) {
    throw Error(where + " is malformed (" + e.what() + ")");
  }
  return header;
}

FeatureStreamWriter::FeatureStreamWriter(std::ostream& out, const FeatureStreamHeader& header)
    : out_(out), pose_size_(PoseSize(header.skeleton.joint_count())) {
  ValidateSkeleton(header.skeleton, "feature stream writer");
  if (header.rig.pelvis < 0 || header.rig.pelvis >= header.skeleton.joint_count()) {
    throw Error("feature stream writer: rig pelvis " + std::to_string(header.rig.pelvis) +
                " is not a joint");
  }
  if (!(header.frame_time > 0.0) || !std::isfinite(header.frame_time)) {
    throw Error("feature stream writer: frame time must be a positive number");
  }
  std::string json_text = FeatureStreamHeaderJson(header);
  std::string bytes(kFeatureStreamMagic, 8);
  PutU32(&bytes, kFeatureStreamVersion);
  PutU32(&bytes, static_cast<uint32_t>(json_text.size()));
  bytes += json_text;
  out_.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!out_) throw Error("cannot write the feature stream header");
}

void FeatureStreamWriter::WriteFrame(const double* pose) {
  buffer_.clear();
  for (int i = 0; i < pose_size_; ++i) {
    // float32 would turn a larger value into inf, which no reader accepts.
    if (!FitsFloat32(pose[i])) {
      throw Error("feature stream frame " + std::to_string(frames_written_) + " value " +
                  std::to_string(i) + " (" + std::to_string(pose[i]) +
                  ") is not finite or beyond float32");
    }
    PutF32(&buffer_, pose[i]);
  }
  out_.write(buffer_.data(), static_cast<std::streamsize>(buffer_.size()));
  if (!out_) throw Error("cannot write feature stream frame " + std::to_string(frames_written_));
  ++frames_written_;
}

FeatureStreamReader::FeatureStreamReader(std::istream& in, const std::string& source_name)
    : in_(in), source_name_(source_name) {
  char fixed[16];
  in_.read(fixed, 16);
  const std::streamsize got = in_.gcount();
  if (got < 8 || std::memcmp(fixed, kFeatureStreamMagic, 8) != 0) {
    throw Error(source_name_ + ": not a silk feature stream (no SILKFEAT magic)");
  }
  if (got < 16) throw Error(source_name_ + ": feature stream truncated inside its preamble");
  const uint32_t version = GetU32(fixed + 8);
  if (version != kFeatureStreamVersion) {
    throw Error(source_name_ + ": feature stream version " + std::to_string(version) +
                " is not supported (this silk reads version " +
                std::to_string(kFeatureStreamVersion) + ")");
  }
  const uint32_t header_bytes = GetU32(fixed + 12);
  if (header_bytes == 0 || header_bytes > kMaxHeaderBytes) {
    throw Error(source_name_ + ": feature stream header length " + std::to_string(header_bytes) +
                " is implausible");
  }
  std::string text(header_bytes, '\0');
  in_.read(text.data(), header_bytes);
  if (static_cast<uint32_t>(in_.gcount()) != header_bytes) {
    throw Error(source_name_ + ": feature stream truncated inside its header (" +
                std::to_string(in_.gcount()) + " of " + std::to_string(header_bytes) + " bytes)");
  }
  header_ = FeatureStreamHeaderOfJson(text, source_name_);
}

bool FeatureStreamReader::ReadFrame(double* pose) {
  const int size = pose_size();
  const size_t frame_bytes = static_cast<size_t>(size) * 4;
  if (header_.frame_count >= 0 && frames_read_ == header_.frame_count) {
    if (in_.peek() != std::char_traits<char>::eof()) {
      throw Error(source_name_ + ": feature stream has more than the " +
                  std::to_string(header_.frame_count) + " frames its header announces");
    }
    return false;
  }
  buffer_.resize(frame_bytes);
  in_.read(buffer_.data(), static_cast<std::streamsize>(frame_bytes));
  const size_t got = static_cast<size_t>(in_.gcount());
  if (got == 0) {
    if (header_.frame_count >= 0) {
      throw Error(source_name_ + ": feature stream truncated: " + std::to_string(frames_read_) +
                  " of the " + std::to_string(header_.frame_count) +
                  " frames its header announces");
    }
    return false;
  }
  if (got < frame_bytes) {
    throw Error(source_name_ + ": feature stream truncated inside frame " +
                std::to_string(frames_read_) + " (" + std::to_string(got) + " of " +
                std::to_string(frame_bytes) + " bytes)");
  }
  for (int i = 0; i < size; ++i) {
    pose[i] = GetF32(buffer_.data() + 4 * i);
    if (!std::isfinite(pose[i])) {
      throw Error(source_name_ + ": feature stream frame " + std::to_string(frames_read_) +
                  " value " + std::to_string(i) + " is not a finite number");
    }
  }
  ++frames_read_;
  return true;
}

std::string FormatFeatureStream(const FeatureClip& clip) {
  FeatureStreamHeader header = clip.header;
  header.frame_count = static_cast<int>(clip.poses.rows());
  if (clip.poses.cols() != PoseSize(header.skeleton.joint_count())) {
    throw Error(
        "feature stream: poses have " + std::to_string(clip.poses.cols()) +
        " values per frame, not 9J+4 = " + std::to_string(PoseSize(header.skeleton.joint_count())));
  }
  std::ostringstream out;
  FeatureStreamWriter writer(out, header);
  for (int f = 0; f < header.frame_count; ++f) writer.WriteFrame(clip.poses.row(f).data());
  return out.str();
}

FeatureClip ParseFeatureStream(const std::string& bytes, const std::string& source_name) {
  std::istringstream in(bytes);
  FeatureStreamReader reader(in, source_name);
  FeatureClip clip;
  clip.header = reader.header();
  const int size = reader.pose_size();
  std::vector<double> values;
  std::vector<double> pose(size);
  while (reader.ReadFrame(pose.data())) values.insert(values.end(), pose.begin(), pose.end());
  clip.header.frame_count = reader.frames_read();
  clip.poses = Eigen::Map<PoseMatrix>(values.data(), reader.frames_read(), size);
  return clip;
}

FeatureClip ReadFeatureStreamFile(const std::string& path) {
  return ParseFeatureStream(ReadWholeFile(path), path == "-" ? "<stdin>" : path);
}

void WriteFeatureStreamFile(const std::string& path, const FeatureClip& clip) {
  WriteFileAtomically(path, FormatFeatureStream(clip));
}

bool LooksLikeFeatureStream(const std::string& bytes) {
  return bytes.size() >= 8 && std::memcmp(bytes.data(), kFeatureStreamMagic, 8) == 0;
}

}  // namespace silk
