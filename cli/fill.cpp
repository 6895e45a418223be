// silk fill: generates the frames of one or more gaps of a BVH clip or a feature stream
// (docs/fill.md). Frames outside the gaps are passed through unchanged.

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "cli/command.h"
#include "cli/options.h"
#include "dataio/bvh.h"
#include "dataio/feature_stream.h"
#include "dataio/features.h"
#include "dataio/ik.h"
#include "dataio/mirror.h"
#include "dataio/reconstruct.h"
#include "lib/fill/fill_clip.h"
#include "lib/fill/inbetweener.h"
#include "lib/util/atomic_file.h"
#include "lib/util/error.h"
#include "lib/util/text.h"
#include "lib/windows/gaps.h"
#include "lib/windows/layout.h"

namespace silk::cli {

namespace {

namespace po = boost::program_options;

// The model file used without --model: $SILK_MODEL, else the shipped model installed beside
// this executable: SILK_MODEL_FROM_BIN (cli/CMakeLists.txt, ../share/silk/models/...) from the
// folder of /proc/self/exe, in an install tree as in the build tree. `where` says which, for
// the error when the file is missing.
struct DefaultModel {
  std::string path;
  std::string where;
};
DefaultModel DefaultModelPath() {
  const char* env = std::getenv("SILK_MODEL");
  if (env && *env) return {env, ""};
  std::error_code error;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", error);
  if (error) {
    return {SILK_MODEL_FROM_BIN, std::string(" (silk's default model, ") + SILK_MODEL_FROM_BIN +
                                     " from silk's folder, which /proc/self/exe did not give)"};
  }
  return {(exe.parent_path() / SILK_MODEL_FROM_BIN).lexically_normal().string(),
          " (silk's default model: " SILK_MODEL_FROM_BIN " from " + exe.string() + ")"};
}

std::string Summary(const std::vector<Gap>& gaps, const std::string& method) {
  std::string frames;
  for (const Gap& gap : gaps) {
    if (!frames.empty()) frames += " + ";
    frames += std::to_string(gap.missing());
  }
  return "filled " + std::to_string(gaps.size()) + (gaps.size() == 1 ? " gap (" : " gaps (") +
         frames + " frames) with " + method;
}

int Run(const Args& args) {
  po::options_description options("options");
  options.add_options()("input", po::value<std::string>()->default_value("-"),
                        "BVH file or feature stream to read (detected by content), - for stdin")(
      "gap", po::value<std::vector<std::string>>()->composing(),
      "A:B, generate frames A+1..B-1 from frames A-9..A and B (repeatable)")(
      "interp", po::bool_switch(),
      "fill by interpolation (SLERP of rotations, LERP of positions) instead of a model")(
      "model", po::value<std::string>(),
      "trained model file (default: $SILK_MODEL, else the shipped model, " SILK_MODEL_FROM_BIN
      " from silk's folder)")(
      "output-format", po::value<std::string>(),
      "bvh or feat (default: from -o's suffix; for stdout the input's format)")(
      "ik", po::value<std::string>()->default_value("legs"),
      "two-bone IK on none, legs or limbs when generated poses become BVH channels")(
      "ik-chains", po::value<std::string>(),
      "explicit IK chains by joint name, \"A,B,C;D,E,F\" (replaces --ik's chains)")(
      "key", po::value<std::vector<std::string>>()->composing(),
      "K[,K2...]: frames inside a gap (A < K < B) kept exactly; the rest of the gap is "
      "generated around them (repeatable)")(
      "root", po::value<std::string>(),
      "keep: the root's trajectory and facing inside the gaps are the input's; FILE.bvh: "
      "taken from that clip of the same skeleton (moved to start at frame A)")(
      "foot-lock", po::value<std::string>()->default_value("off"),
      "auto: pin each planted foot inside the gaps (two-bone IK, easing in and out); off")(
      "feet", po::value<std::string>(),
      "foot joints for --foot-lock, by name, e.g. LeftFoot,RightFoot (default: the leg chains' "
      "ends)")("contact-height", po::value<double>()->default_value(ContactThresholds{}.height),
               "a foot is planted below this height (file units above y = 0) ...")(
      "contact-speed", po::value<double>()->default_value(ContactThresholds{}.speed),
      "... and below this horizontal speed (file units per frame)");
  AddFillMethodOptions(options);
  AddJointMapOption(options);
  po::positional_options_description positional;
  positional.add("input", 1);
  AddOutputOption(options,
                  "file to write (default -: stdout); a .bvh suffix writes BVH, any other a "
                  "feature stream");
  AddDeviceOption(options);
  AddGemmOption(options);
  po::variables_map vm;
  if (!ParseOrHelp(args, "fill",
                   "[IN|-] --gap A:B [--gap C:D ...] [--interp | --model M] [-o OUT|-] "
                   "[--output-format bvh|feat] [--ik none|legs|limbs] [--key K,...] "
                   "[--root keep|FILE.bvh] [--foot-lock auto|off]",
                   "Generates frames A+1..B-1 of each gap from the 10 frames up to A and the "
                   "keyframe B. Input and output are BVH or silk feature streams; frames outside "
                   "the gaps are copied unchanged. Gaps must not overlap, and each gap's 10 "
                   "context frames must lie outside the other gaps.",
                   options, positional, vm)) {
    return 0;
  }
  if (!vm.count("gap")) throw Error("no gap given: pass --gap A:B (frames A+1..B-1 are generated)");
  const std::string input = vm["input"].as<std::string>();
  const std::string output = OutputOption(vm, "-");
  FillRequest request;
  request.clip_name = input == "-" ? "<stdin>" : input;
  for (const std::string& text : vm["gap"].as<std::vector<std::string>>())
    request.gaps.push_back(ParseGap(text));
  if (vm.count("key"))
    for (const std::string& text : vm["key"].as<std::vector<std::string>>())
      for (int key : ParseKeyList(text)) request.keys.push_back(key);
  const std::string root_option = vm.count("root") ? vm["root"].as<std::string>() : "";
  if (vm.count("root") && root_option.empty())
    throw Error("--root: expected keep or a BVH file of the same skeleton");
  const std::string foot_lock = vm["foot-lock"].as<std::string>();
  CheckChoice("foot-lock", foot_lock, {"auto", "off"});
  if (vm.count("feet") && foot_lock != "auto") throw Error("--feet needs --foot-lock auto");
  request.foot_lock = foot_lock == "auto";
  if (vm.count("feet")) request.feet = vm["feet"].as<std::string>();
  request.contacts.height = vm["contact-height"].as<double>();
  request.contacts.speed = vm["contact-speed"].as<double>();
  if (!(request.contacts.height > 0) || !(request.contacts.speed > 0))
    throw Error("--contact-height and --contact-speed must be positive");
  request.ik = ParseIkMode(vm["ik"].as<std::string>());
  if (vm.count("ik-chains")) request.ik_chains = vm["ik-chains"].as<std::string>();
  request.joint_map = JointMapOption(vm);
  FillMethod method = FillMethodOptions(vm);
  const bool interp = vm["interp"].as<bool>();
  if (interp && vm.count("model")) throw Error("--interp and --model exclude each other");
  const DefaultModel default_model = DefaultModelPath();
  const std::string model_path =
      interp ? "" : (vm.count("model") ? vm["model"].as<std::string>() : default_model.path);
  const std::string format_option =
      vm.count("output-format") ? vm["output-format"].as<std::string>() : "";
  if (!format_option.empty()) ParseClipFormat(format_option);

  const std::string bytes = ReadWholeFile(input);
  const bool bvh_input = LooksLikeBvh(bytes);
  if (!bvh_input && !LooksLikeFeatureStream(bytes)) {
    throw Error(request.clip_name + ": neither a BVH file (HIERARCHY) nor a silk feature stream " +
                "(SILKFEAT)" + (bytes.empty() ? ": the input is empty" : ""));
  }
  const ClipFormat output_format =
      OutputClipFormat(output, format_option, bvh_input ? ClipFormat::kBvh : ClipFormat::kFeat);
  std::unique_ptr<Inbetweener> model;
  if (!interp) {
    if (!vm.count("model") && !std::ifstream(model_path))
      throw Error("no model at " + model_path + default_model.where +
                  ": pass --model FILE (or --interp, or set SILK_MODEL)");
    model = std::make_unique<Inbetweener>(model_path, DeviceOption(vm));
    method.model = model.get();
  }
  std::string method_name = interp ? "interpolation" : "the model " + model_path;
  if (model && method.interpolation_blend && !model->interpolation_blend().empty())
    method_name += " and its interpolation blend (gaps of up to " +
                   std::to_string(model->interpolation_blend().missing.back()) + " frames)";
  Motion root_clip;
  if (root_option == "keep") {
    request.root = RootSource::kKeep;
  } else if (!root_option.empty()) {
    request.root = RootSource::kClip;
    root_clip = ParseBvh(ReadWholeFile(root_option), root_option);
    request.root_clip = &root_clip;
    request.root_clip_name = root_option;
  }

  FillReport report;
  if (bvh_input) {
    Motion motion = ParseBvh(bytes, request.clip_name);
    // A feature stream stores the names as JSON.
    if (output_format == ClipFormat::kFeat) CheckUtf8Names(motion.skeleton, request.clip_name);
    report = FillClip(&motion, request, method);
    if (output_format == ClipFormat::kBvh) {
      WriteFileAtomically(output, FormatBvh(motion));
    } else {
      FeatureClip clip;
      clip.header.skeleton = motion.skeleton;
      clip.header.frame_time = motion.frame_time;
      // Poses for a model's skeleton with the rig it was trained with.
      clip.header.rig = model && report.mapping.empty() ? model->rig() : DetectFeatureRig(motion);
      clip.poses = PosesOf(motion, clip.header.rig);
      WriteFileAtomically(output, FormatFeatureStream(clip));
    }
  } else {
    FeatureClip clip = ParseFeatureStream(bytes, request.clip_name);
    report = FillClip(&clip, request, method);
    if (output_format == ClipFormat::kFeat) {
      WriteFileAtomically(output, FormatFeatureStream(clip));
    } else {
      ReconstructOptions reconstruct;
      reconstruct.ik_chains = IkChainsOf(clip.header.skeleton, request);
      WriteFileAtomically(output, FormatBvh(MotionOfPoses(clip.poses, clip.header.skeleton,
                                                          clip.header.frame_time, reconstruct)));
    }
  }
  const std::vector<Gap>& gaps = report.gaps;
  const std::vector<int>& keys = request.keys;
  std::string extras;
  if (!keys.empty()) {
    extras += std::string(keys.size() == 1 ? "key" : "keys");
    for (size_t i = 0; i < keys.size(); ++i) extras += (i ? ", " : " ") + std::to_string(keys[i]);
  }
  if (!root_option.empty())
    extras += std::string(extras.empty() ? "" : "; ") + "root path from " +
              (root_option == "keep" ? std::string("the input") : root_option);
  if (foot_lock == "auto") extras += std::string(extras.empty() ? "" : "; ") + "feet locked";
  if (!report.mapping.empty()) std::cerr << "silk fill: " << report.mapping << "\n";
  std::cerr << "silk fill: " << Summary(gaps, method_name) << (extras.empty() ? "" : " (" + extras + ")")
            << "\n";
  return 0;
}

const Registration kRegistration{"fill", "generate the frames of gaps (model or interpolation)",
                                 &Run};

}  // namespace

}  // namespace silk::cli
