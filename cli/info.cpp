// silk info: what a BVH file or a feature stream holds (detected by content).

#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "cli/command.h"
#include "dataio/bvh.h"
#include "dataio/feature_stream.h"
#include "dataio/features.h"
#include "dataio/joint_map.h"
#include "lib/model/model_file.h"
#include "lib/util/atomic_file.h"
#include "lib/util/error.h"

namespace silk::cli {

namespace {

namespace po = boost::program_options;
using nlohmann::json;

std::string ChannelList(const Joint& joint) {
  std::string out;
  for (const Channel& c : joint.channels) {
    if (!out.empty()) out += ' ';
    out += std::string(1, "XYZ"[c.axis]) + (c.is_rotation ? "rot" : "pos");
  }
  return out.empty() ? "-" : out;
}

std::string Fixed(double v, int decimals) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.*f", decimals, v);
  return buffer;
}

std::string Triple(const Vec3& v) {
  return Fixed(v.x(), 4) + " " + Fixed(v.y(), 4) + " " + Fixed(v.z(), 4);
}

json JsonOfVec3(const Vec3& v) { return json::array({v.x(), v.y(), v.z()}); }

struct Summary {
  std::string format;
  Skeleton skeleton;
  int frames = 0;
  double frame_time = 0;
  bool has_rig = false;
  FeatureRig rig;
  std::string rig_error;       // why a BVH's rig could not be detected
  bool has_joint_map = false;  // --joint-map given
  JointMap joint_map;
};

// The skeleton's joint map: FindJointMap for "auto", else the map file (its errors name it).
JointMap JointMapOf(const std::string& option, const std::string& source, const Motion& motion) {
  if (option != "auto") return ReadJointMapFile(option, motion);
  try {
    return FindJointMap(motion);
  } catch (const Error& e) {
    throw Error(source + ": " + e.what());
  }
}

std::string JointNameOrDash(const Skeleton& skeleton, int joint) {
  return joint < 0 ? std::string("-") : skeleton.joints[joint].name;
}

void PrintJointMap(const Summary& s, std::ostringstream& out) {
  const JointMap& map = s.joint_map;
  const std::vector<int> unmapped = map.unmapped(s.skeleton);
  const int mapped = s.skeleton.joint_count() - static_cast<int>(unmapped.size());
  out << "  joint map: " << map.found_by << "; " << mapped << " of " << s.skeleton.joint_count()
      << " joints mapped, spine " << map.spine_count() << ", neck " << map.neck_count() << "\n";
  for (int slot = 0; slot < kSlotCount; ++slot) {
    char line[512];
    std::snprintf(line, sizeof(line), "    %-12s %-28s %s\n", SlotName(slot),
                  JointNameOrDash(s.skeleton, map.joint[slot]).c_str(),
                  map.joint[slot] < 0 ? (IsRequiredSlot(slot) ? "(required)" : "")
                                      : map.slot_found_by[slot].c_str());
    out << line;
  }
  out << "  unmapped joints (" << unmapped.size() << "):";
  if (unmapped.empty()) out << " none";
  for (int j : unmapped) out << " " << s.skeleton.joints[j].name;
  out << "\n";
}

json JsonOfJointMap(const Summary& s) {
  const JointMap& map = s.joint_map;
  json slots = json::object();
  for (int slot = 0; slot < kSlotCount; ++slot) {
    const int joint = map.joint[slot];
    slots[SlotName(slot)] = joint < 0 ? json(nullptr)
                                      : json{{"joint", s.skeleton.joints[joint].name},
                                             {"index", joint},
                                             {"found_by", map.slot_found_by[slot]}};
  }
  json unmapped = json::array();
  for (int j : map.unmapped(s.skeleton)) unmapped.push_back(s.skeleton.joints[j].name);
  return {{"found_by", map.found_by},
          {"spine_count", map.spine_count()},
          {"neck_count", map.neck_count()},
          {"slots", slots},
          {"unmapped", unmapped}};
}

void PrintText(const std::string& path, const Summary& s) {
  const int joints = s.skeleton.joint_count();
  std::ostringstream out;
  out << path << ": " << s.format << "\n";
  out << "  frames " << s.frames << ", frame time " << Fixed(s.frame_time, 7) << " s ("
      << Fixed(1.0 / s.frame_time, 3) << " fps), duration " << Fixed(s.frames * s.frame_time, 3)
      << " s\n";
  out << "  joints " << joints << ", channels per frame " << s.skeleton.channel_count() << "\n";
  if (s.has_rig) {
    out << "  feature rig: pelvis " << s.skeleton.joints[s.rig.pelvis].name << " (joint "
        << s.rig.pelvis << "), forward " << FormatForwardAxis(s.rig.forward)
        << " of the pelvis, up +Y\n";
  } else {
    out << "  feature rig: not detectable (" << s.rig_error << ")\n";
  }
  out << "  pose layout: " << PoseSize(joints) << " values = trajectory x,z [0,2) cos,sin [2,4)"
      << " positions [4," << PoseRotationOffset(joints) << ") 6D [" << PoseRotationOffset(joints)
      << "," << PoseSize(joints) << "); model input " << InputSize(joints) << "\n";
  out << "  #   joint                     parent                    channels"
         "                          offset / end site\n";
  for (int j = 0; j < joints; ++j) {
    const Joint& joint = s.skeleton.joints[j];
    char line[512];
    std::snprintf(line, sizeof(line), "  %-3d %-25s %-25s %-33s %s%s\n", j, joint.name.c_str(),
                  joint.parent < 0 ? "-" : s.skeleton.joints[joint.parent].name.c_str(),
                  ChannelList(joint).c_str(), Triple(joint.offset).c_str(),
                  joint.end_site ? (" / " + Triple(*joint.end_site)).c_str() : "");
    out << line;
  }
  if (s.has_joint_map) PrintJointMap(s, out);
  std::cout << out.str();
}

void PrintJson(const std::string& path, const Summary& s) {
  const int joints = s.skeleton.joint_count();
  json list = json::array();
  for (int j = 0; j < joints; ++j) {
    const Joint& joint = s.skeleton.joints[j];
    json channels = json::array();
    for (const Channel& c : joint.channels) {
      channels.push_back(std::string(1, "XYZ"[c.axis]) + (c.is_rotation ? "rotation" : "position"));
    }
    list.push_back({{"index", j},
                    {"name", joint.name},
                    {"parent", joint.parent},
                    {"parent_name", joint.parent < 0 ? "" : s.skeleton.joints[joint.parent].name},
                    {"channels", channels},
                    {"offset", JsonOfVec3(joint.offset)},
                    {"end_site", joint.end_site ? JsonOfVec3(*joint.end_site) : json(nullptr)}});
  }
  json rig;
  if (s.has_rig) {
    rig = {{"pelvis", s.rig.pelvis},
           {"pelvis_name", s.skeleton.joints[s.rig.pelvis].name},
           {"forward_axis", FormatForwardAxis(s.rig.forward)}};
  } else {
    rig = {{"error", s.rig_error}};
  }
  json j = {{"file", path},
            {"format", s.format},
            {"frames", s.frames},
            {"frame_time", s.frame_time},
            {"fps", 1.0 / s.frame_time},
            {"duration_s", s.frames * s.frame_time},
            {"channel_count", s.skeleton.channel_count()},
            {"joints", list},
            {"rig", rig},
            {"layout",
             {{"joints", joints},
              {"pose_size", PoseSize(joints)},
              {"input_size", InputSize(joints)},
              {"position_offset", PosePositionOffset()},
              {"rotation_offset", PoseRotationOffset(joints)}}}};
  if (s.has_joint_map) j["joint_map"] = JsonOfJointMap(s);
  std::cout << j.dump(2) << "\n";
}

// A safetensors file starts with a little-endian u64 header length and a JSON object.
bool LooksLikeSafetensors(const std::string& bytes) {
  if (bytes.size() < 10) return false;
  uint64_t length = 0;
  for (int i = 7; i >= 0; --i) length = (length << 8) | static_cast<unsigned char>(bytes[i]);
  return bytes[8] == '{' && length <= bytes.size() - 8;
}

// A silk model file: sizes, training step and options, skeleton, feature layout and fill
// options.
int PrintModel(const std::string& path, bool as_json) {
  const ModelFile model = LoadModelFile(path);
  const ModelMetadata& m = model.meta;
  int64_t parameters = 0;
  for (const auto& [name, tensor] : model.tensors)
    if (name.rfind("norm.", 0) != 0) parameters += tensor.element_count();
  std::vector<std::string> joints;
  for (const json& joint : m.skeleton.value("joints", json::array()))
    joints.push_back(joint.value("name", std::string("?")));
  // Who wrote the file; null / "unknown" for files from before silk recorded it.
  const json version = m.silk_version.empty() ? json(nullptr) : json(m.silk_version);
  const json commit = m.silk_commit.empty() ? json(nullptr) : json(m.silk_commit);
  if (as_json) {
    json out = {{"file", path},
                {"format", "silk model"},
                {"parameters", parameters},
                {"training_step", m.training_step},
                {"training_options", m.training_options},
                {"feature_layout", m.feature_layout},
                {"fill_options", m.fill_options},
                {"joints", joints},
                {"silk_version", version},
                {"silk_commit", commit}};
    out.update(ModelConfigJson(m.config));  // preset, d_model, layers, heads, d_ff, d_in, d_out
    std::cout << out.dump(2) << "\n";
    return 0;
  }
  std::cout << path << ": silk model (safetensors)\n"
            << "  preset " << m.config.preset << ": d_model " << m.config.d_model << ", "
            << m.config.layers << " layers, " << m.config.heads << " heads, d_ff " << m.config.d_ff
            << "; " << parameters << " parameters; input " << m.config.d_in << ", output "
            << m.config.d_out << "\n"
            << "  trained " << m.training_step << " steps; options " << m.training_options.dump()
            << "\n"
            << "  skeleton: " << joints.size() << " joints ("
            << (joints.empty() ? std::string() : joints.front()) << " ...)\n"
            << "  feature layout: " << m.feature_layout.dump() << "\n"
            << "  fill options: "
            << (m.fill_options.empty() ? std::string("none (the raw output)")
                                       : m.fill_options.dump())
            << "\n"
            << "  written by "
            << (m.silk_version.empty()
                    ? std::string("a silk that did not record its version")
                    : "silk " + m.silk_version + " (commit " +
                          (m.silk_commit.empty() ? std::string("unknown") : m.silk_commit) + ")")
            << "\n";
  return 0;
}

int Run(const Args& args) {
  po::options_description options("options");
  options.add_options()("file", po::value<std::string>()->required(),
                        "BVH file, feature stream (or - for stdin), or a silk model file")(
      "json", "print JSON")(
      "joint-map", po::value<std::string>(),
      "auto|FILE: also show which joint fills which humanoid slot (pelvis, spine1.., head, "
      "thigh_l, ..., dataio/joint_map.h), found by names and the hierarchy (auto) or read from a "
      "map file of `rig_joint slot` lines; an error for a rig that is not a humanoid");
  po::positional_options_description positional;
  positional.add("file", 1);
  po::variables_map vm;
  if (!ParseOrHelp(args, "info", "FILE|- [--json] [--joint-map auto|MAP]",
                   "Shows the skeleton (joints, parents, channels, offsets), frame count, frame "
                   "rate, duration, feature rig and pose layout of a BVH file or a feature stream "
                   "(told apart by their first bytes); for a silk model file, its sizes, training "
                   "step and options, skeleton and feature layout.",
                   options, positional, vm)) {
    return 0;
  }
  const std::string path = vm["file"].as<std::string>();
  const std::string source = path == "-" ? "<stdin>" : path;
  const std::string bytes = ReadWholeFile(path);
  const std::string joint_map = vm.count("joint-map") ? vm["joint-map"].as<std::string>() : "";
  if (path != "-" && LooksLikeSafetensors(bytes)) {
    if (!joint_map.empty()) {
      throw Error(path + ": --joint-map needs a BVH file or a feature stream, not a model file");
    }
    return PrintModel(path, vm.count("json") > 0);
  }
  Summary s;
  if (LooksLikeFeatureStream(bytes)) {
    FeatureClip clip = ParseFeatureStream(bytes, source);
    s.format = "silk feature stream v" + std::to_string(kFeatureStreamVersion);
    s.skeleton = clip.header.skeleton;
    s.frames = static_cast<int>(clip.poses.rows());
    s.frame_time = clip.header.frame_time;
    s.has_rig = true;
    s.rig = clip.header.rig;
    if (!joint_map.empty()) {
      // A feature stream keeps no channel values: the map sees the skeleton's rest pose.
      Motion rest;
      rest.skeleton = s.skeleton;
      rest.frame_count = 1;
      rest.values.assign(s.skeleton.channel_count(), 0.0);
      s.joint_map = JointMapOf(joint_map, source, rest);
      s.has_joint_map = true;
    }
  } else if (LooksLikeBvh(bytes)) {
    Motion motion = ParseBvh(bytes, source);
    s.format = "BVH";
    s.skeleton = motion.skeleton;
    s.frames = motion.frame_count;
    s.frame_time = motion.frame_time;
    try {
      s.rig = DetectFeatureRig(motion);
      s.has_rig = true;
    } catch (const Error& e) {
      s.rig_error = e.what();
    }
    if (!joint_map.empty()) {
      s.joint_map = JointMapOf(joint_map, source, motion);
      s.has_joint_map = true;
    }
  } else {
    throw Error(source + ": neither a BVH file (HIERARCHY) nor a silk feature stream (SILKFEAT)");
  }
  if (vm.count("json")) {
    PrintJson(path, s);
  } else {
    PrintText(path, s);
  }
  return 0;
}

const Registration kRegistration{"info", "what a BVH file or feature stream holds", &Run};

}  // namespace

}  // namespace silk::cli
