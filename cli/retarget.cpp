// silk retarget: BVH clips (or a feature stream) of one humanoid rig carried onto another rig's
// skeleton, slot by slot through the joint maps (dataio/joint_map.h, dataio/retarget.h,
// docs/retargeting.md), at the target's frame rate.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <system_error>
#include <utility>
#include <vector>

#include "cli/command.h"
#include "cli/options.h"
#include "dataio/bvh.h"
#include "dataio/feature_stream.h"
#include "dataio/features.h"
#include "dataio/joint_map.h"
#include "dataio/reconstruct.h"
#include "dataio/retarget.h"
#include "lib/fill/through_map.h"
#include "lib/model/model_file.h"
#include "lib/model/model_io.h"
#include "lib/util/atomic_file.h"
#include "lib/util/error.h"
#include "lib/util/text.h"
#include "lib/windows/layout.h"

namespace silk::cli {

namespace {

namespace po = boost::program_options;
namespace fs = std::filesystem;

std::string Number(double value) {
  std::ostringstream s;
  s.precision(4);
  s << value;
  return s.str();
}

std::string FpsText(double fps) { return Number(fps) + " fps"; }

// A safetensors file starts with a little-endian u64 header length and a JSON object.
bool LooksLikeSafetensors(const std::string& bytes) {
  if (bytes.size() < 10) return false;
  uint64_t length = 0;
  for (int i = 7; i >= 0; --i) length = (length << 8) | static_cast<unsigned char>(bytes[i]);
  return bytes[8] == '{' && length <= bytes.size() - 8;
}

// The rig clips are carried onto.
struct Target {
  std::string path;
  bool model = false;
  RigProfile profile;
  double fps = 30;
  // A model's own feature rig (its feature layout's pelvis and forward axis), for feature
  // stream output; a BVH target's is detected on each retargeted clip.
  FeatureRig model_rig;
};

Target LoadTarget(const std::string& path) {
  if (path == "-") throw Error("--to -: the target must be a file (stdin is for the input)");
  if (path.empty()) throw Error("--to: expected a BVH file or a silk model file");
  std::error_code ec;
  if (fs::is_directory(path, ec))
    throw Error("--to " + path + ": a folder; expected a BVH file or a silk model file");
  const std::string bytes = ReadWholeFile(path);
  Target target;
  target.path = path;
  const bool safetensors_suffix = EndsWith(Lower(path), ".safetensors");
  if (LooksLikeBvh(bytes) && !safetensors_suffix) {
    const Motion motion = ParseBvh(bytes, path);
    JointMap map;
    try {
      map = FindJointMap(motion);
    } catch (const Error& e) {
      throw Error("--to " + path + ": " + e.what());
    }
    target.profile = ProfileOfMotion(motion, map);
    target.fps = motion.fps();
    return target;
  }
  if (!safetensors_suffix && !LooksLikeSafetensors(bytes))
    throw Error("--to " + path +
                ": neither a BVH file (HIERARCHY) nor a silk model file (.safetensors)" +
                (bytes.empty() ? ": the file is empty" : ""));
  target.model = true;
  const ModelFile file = ParseModelFile(bytes, path);
  target.model_rig = ModelFeatureRigOf(file, path);
  try {
    target.profile = ModelRigProfile(file, path);
  } catch (const Error& e) {
    const std::string what = e.what();
    if (what.find("not a humanoid") != std::string::npos) throw Error("--to " + path + ": " + what);
    throw;
  }
  if (target.model_rig.pelvis < 0 || target.model_rig.pelvis >= target.profile.skeleton.joint_count())
    throw Error(path + ": the feature layout's pelvis " + std::to_string(target.model_rig.pelvis) +
                " is not a joint of its skeleton");
  target.fps = ModelFramesPerSecond(file);
  return target;
}

// One input: a path ("-" for stdin) and, in folder mode, the file it writes.
struct Input {
  std::string path;
  std::string name;    // in messages: the path, or "<stdin>"
  std::string output;  // folder mode: OUT/NAME.bvh
};

// The clip of an input's bytes: a BVH file, or a feature stream rebuilt as a Motion.
Motion MotionOfBytes(const std::string& bytes, const std::string& name, ClipFormat* format) {
  if (LooksLikeBvh(bytes)) {
    *format = ClipFormat::kBvh;
    return ParseBvh(bytes, name);
  }
  if (LooksLikeFeatureStream(bytes)) {
    *format = ClipFormat::kFeat;
    const FeatureClip clip = ParseFeatureStream(bytes, name);
    return MotionOfPoses(clip.poses, clip.header.skeleton, clip.header.frame_time);
  }
  throw Error(name + ": neither a BVH file (HIERARCHY) nor a silk feature stream (SILKFEAT)" +
              (bytes.empty() ? ": the input is empty" : ""));
}

// How one clip goes onto the target: its map and the retargeter; checked before anything is
// written.
struct Plan {
  JointMap map;
  std::unique_ptr<Retargeter> retargeter;
};

Plan PlanClip(const Motion& motion, const std::string& name, const std::string& joint_map_file,
              const Target& target) {
  if (!(motion.fps() >= kMinFramesPerSecond))
    throw Error(name + ": " + FpsText(motion.fps()) + " is below the " +
                FpsText(kMinFramesPerSecond) + " silk retargets from");
  Plan plan;
  try {
    plan.map = joint_map_file.empty() ? FindJointMap(motion) : ReadJointMapFile(joint_map_file, motion);
    plan.retargeter =
        std::make_unique<Retargeter>(ProfileOfMotion(motion, plan.map), target.profile);
  } catch (const Error& e) {
    throw Error(name + ": " + e.what());
  }
  return plan;
}

// The clip at `fps` (ResampleMotion: unchanged frames at nearly the same rate), retargeted.
Motion Convert(const Motion& motion, const Plan& plan, double fps) {
  return RetargetMotion(ResampleMotion(motion, fps), *plan.retargeter);
}

std::string Encode(const Motion& motion, ClipFormat format, const Target& target) {
  if (format == ClipFormat::kBvh) return FormatBvh(motion);
  CheckUtf8Names(motion.skeleton, target.path);
  FeatureClip clip;
  clip.header.skeleton = motion.skeleton;
  clip.header.frame_time = motion.frame_time;
  clip.header.rig = target.model ? target.model_rig : DetectFeatureRig(motion);
  clip.poses = PosesOf(motion, clip.header.rig);
  return FormatFeatureStream(clip);
}

// The stderr line of one clip.
std::string Describe(const Input& input, const Motion& in, const Plan& plan, const Target& target,
                     const Motion& out, const std::string& output) {
  const std::string mapping = DescribeMapping(plan.map, in.skeleton, target.profile.map,
                                              target.profile.skeleton, "target", "dropped");
  return input.name + ": " + mapping + "; scale " + Number(plan.retargeter->scale()) + "; " +
         std::to_string(in.frame_count) + " frames at " + FpsText(in.fps()) + " -> " +
         std::to_string(out.frame_count) + " at " + FpsText(out.fps()) + "; wrote " +
         (output == "-" ? std::string("stdout") : output);
}

// The *.bvh files of a folder (not recursive), sorted by name.
std::vector<std::string> BvhFilesIn(const std::string& folder) {
  std::vector<std::string> files;
  std::error_code ec;
  for (fs::directory_iterator it(folder, ec), end; !ec && it != end; it.increment(ec)) {
    const fs::path& p = it->path();
    std::error_code type_ec;
    if (EndsWith(Lower(p.filename().string()), ".bvh") && fs::is_regular_file(p, type_ec))
      files.push_back(p.string());
  }
  if (ec) throw Error(folder + ": cannot list the folder: " + ec.message());
  std::sort(files.begin(), files.end());
  if (files.empty()) throw Error(folder + ": no *.bvh files in the folder");
  return files;
}

bool SameFile(const std::string& a, const std::string& b) {
  std::error_code ec;
  if (fs::equivalent(a, b, ec)) return true;
  const fs::path ca = fs::weakly_canonical(a, ec);
  if (ec) return false;
  const fs::path cb = fs::weakly_canonical(b, ec);
  return !ec && ca == cb;
}

int Run(const Args& args) {
  po::options_description options("options");
  options.add_options()(
      "input", po::value<std::vector<std::string>>()->composing(),
      "BVH files, folders (their *.bvh files, not recursive, in name order), or - for stdin "
      "(a BVH file or a silk feature stream, told apart by content)")(
      "to", po::value<std::string>(),
      "the target rig: a BVH file (its skeleton; its own motion profiles the rig) or a silk "
      "model file (.safetensors, or detected by content: its skeleton and mean pose)")(
      "output-format", po::value<std::string>(),
      "bvh or feat (default: from -o's suffix; stdout: the input's format; a folder: bvh, feat "
      "writes NAME.feat); must not contradict a .bvh or .feat suffix")(
      "fps", po::value<double>(),
      "output frame rate (default: the target BVH's, or the model's training rate); at least 10")(
      "joint-map", po::value<std::string>(),
      "a file of 'rig_joint slot' lines mapping the inputs' joints (default: found by names, "
      "else the hierarchy; docs/retargeting.md); used for every input");
  AddOutputOption(
      options,
      "one input: the file to write (- for stdout, the default); a .bvh suffix writes BVH, any "
      "other a feature stream, stdout the input's format. A folder or several inputs: the "
      "folder (created if missing) that gets one file per input, named after it (NAME.bvh)");
  po::positional_options_description positional;
  positional.add("input", -1);
  po::variables_map vm;
  if (!ParseOrHelp(
          args, "retarget",
          "IN... --to TARGET [-o OUT] [--fps F] [--joint-map FILE] [--output-format bvh|feat]",
          "Carries the motion of humanoid clips onto the skeleton of another rig, slot by slot "
          "through each rig's joint map (pelvis, spine, neck, head, arms, legs): every mapped "
          "joint takes the source joint's anatomical orientation, the hip centre's path is "
          "scaled by the ratio of leg lengths, joints no slot names keep the target's mean "
          "pose. Each clip is first resampled to the output frame rate (default: the target's) "
          "when its own differs by more than 0.1 %; then every output frame is one retargeted "
          "frame. Feature stream output uses the target's feature rig (a model's own, else "
          "detected on the retargeted clip). A feature stream input is rebuilt as a BVH clip "
          "first. Every input's map is checked before anything is written; a rig without two "
          "legs, two arms and a head, a map file naming a joint the clip lacks or a slot "
          "twice, or a frame rate below 10 fps is an error and nothing is written. One line "
          "per clip on stderr: what was mapped, the scale, frames and frame rates.",
          options, positional, vm)) {
    return 0;
  }
  if (!vm.count("input")) throw Error("no input given: pass BVH files, folders or - (stdin)");
  if (!vm.count("to")) throw Error("no target given: pass --to TARGET.bvh or --to MODEL.safetensors");
  const std::optional<std::string> given_output = GivenOutput(vm);
  const bool output_given = given_output.has_value();
  const std::string output = given_output.value_or("-");
  if (output.empty()) throw Error("-o: expected a file, a folder or -");
  const std::string format_option =
      vm.count("output-format") ? vm["output-format"].as<std::string>() : "";
  if (!format_option.empty()) ParseClipFormat(format_option);
  std::optional<double> fps_option;
  if (vm.count("fps")) {
    const double fps = vm["fps"].as<double>();
    if (!(fps >= kMinFramesPerSecond) || !std::isfinite(fps))
      throw Error("--fps " + Number(fps) + ": below the " + FpsText(kMinFramesPerSecond) +
                  " silk retargets to (or not a number)");
    fps_option = fps;
  }
  const std::string joint_map_file =
      vm.count("joint-map") ? vm["joint-map"].as<std::string>() : "";
  if (vm.count("joint-map") && joint_map_file.empty()) throw Error("--joint-map: expected a file");

  // The inputs, and whether the output is a folder.
  const std::vector<std::string> arguments = vm["input"].as<std::vector<std::string>>();
  std::vector<Input> inputs;
  bool folder_input = false;
  for (const std::string& argument : arguments) {
    if (argument == "-") {
      if (arguments.size() > 1)
        throw Error("- (stdin) must be the only input: several inputs write a folder");
      inputs.push_back({"-", "<stdin>", ""});
      continue;
    }
    std::error_code ec;
    if (fs::is_directory(argument, ec)) {
      folder_input = true;
      for (const std::string& file : BvhFilesIn(argument)) inputs.push_back({file, file, ""});
    } else if (fs::exists(argument, ec)) {
      inputs.push_back({argument, argument, ""});
    } else {
      throw Error(argument + ": no such file or folder");
    }
  }
  std::error_code ec;
  const bool output_is_folder = output != "-" && fs::is_directory(output, ec);
  const bool folder_mode = folder_input || inputs.size() > 1 || (output_is_folder && inputs[0].path != "-");
  ClipFormat folder_format = ClipFormat::kBvh;
  if (folder_mode) {
    if (!output_given || output == "-")
      throw Error(std::string(folder_input ? "a folder input writes" : "several inputs write") +
                  " a folder: pass -o FOLDER");
    if (fs::exists(output, ec) && !output_is_folder)
      throw Error("-o " + output + ": not a folder (a folder input or several inputs write one)");
    folder_format = format_option.empty() ? ClipFormat::kBvh : ParseClipFormat(format_option);
    std::map<std::string, std::string> taken;  // output file -> the input that writes it
    for (Input& input : inputs) {
      const std::string file =
          fs::path(input.path).stem().string() + (folder_format == ClipFormat::kBvh ? ".bvh" : ".feat");
      input.output = (fs::path(output) / file).string();
      const auto [at, inserted] = taken.emplace(file, input.path);
      if (!inserted)
        throw Error(input.path + " and " + at->second + " would both write " + input.output);
      if (SameFile(input.path, input.output))
        throw Error(input.path + ": the output " + input.output + " would replace the input");
    }
  } else if (output != "-" && inputs[0].path != "-" && SameFile(inputs[0].path, output)) {
    throw Error("-o " + output + ": the output would replace the input");
  }

  const Target target = LoadTarget(vm["to"].as<std::string>());
  const double out_fps = fps_option ? *fps_option : target.fps;
  if (!(out_fps >= kMinFramesPerSecond))
    throw Error("--to " + target.path + ": its " + FpsText(out_fps) + " is below the " +
                FpsText(kMinFramesPerSecond) + " silk retargets to: pass --fps F");

  if (!folder_mode) {
    const Input& input = inputs[0];
    ClipFormat input_format = ClipFormat::kBvh;
    const Motion motion = MotionOfBytes(ReadWholeFile(input.path), input.name, &input_format);
    const ClipFormat format = OutputClipFormat(output, format_option, input_format);
    const Plan plan = PlanClip(motion, input.name, joint_map_file, target);
    const Motion out = Convert(motion, plan, out_fps);
    WriteFileAtomically(output, Encode(out, format, target));
    std::cerr << "silk retarget: " << Describe(input, motion, plan, target, out, output) << "\n";
    return 0;
  }

  // Folder mode: every input's map is checked first, so that a bad clip writes nothing.
  for (const Input& input : inputs) {
    ClipFormat input_format = ClipFormat::kBvh;
    const Motion motion = MotionOfBytes(ReadWholeFile(input.path), input.name, &input_format);
    PlanClip(motion, input.name, joint_map_file, target);
  }
  if (!output_is_folder) {
    fs::create_directories(output, ec);
    if (ec) throw Error("-o " + output + ": cannot create the folder: " + ec.message());
  }
  const int count = static_cast<int>(inputs.size());
  for (int i = 0; i < count; ++i) {
    const Input& input = inputs[i];
    ClipFormat input_format = ClipFormat::kBvh;
    const Motion motion = MotionOfBytes(ReadWholeFile(input.path), input.name, &input_format);
    const Plan plan = PlanClip(motion, input.name, joint_map_file, target);
    const Motion out = Convert(motion, plan, out_fps);
    WriteFileAtomically(input.output, Encode(out, folder_format, target));
    std::cerr << "silk retarget: [" << i + 1 << "/" << count << "] "
              << Describe(input, motion, plan, target, out, input.output) << "\n";
  }
  return 0;
}

const Registration kRegistration{"retarget", "carry humanoid clips onto another rig's skeleton",
                                 &Run};

}  // namespace

}  // namespace silk::cli
