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
#include "dataio/bvh.h"
#include "dataio/feature_stream.h"
#include "dataio/features.h"
#include "dataio/ik.h"
#include "dataio/mirror.h"
#include "dataio/reconstruct.h"
#include "dataio/joint_map.h"
#include "dataio/retarget.h"
#include "lib/fill/inbetweener.h"
#include "lib/fill/through_map.h"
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

// The trained model as a PoseFiller, checked against the clip's skeleton and rig, with the
// mirror average `mirror` asks for (docs/fill.md, "Mirror average").
PoseFiller ModelFiller(Inbetweener& model, const Skeleton& skeleton, const FeatureRig& rig,
                       MirrorMode mirror) {
  model.CheckInput(skeleton, rig);
  model.set_mirror_average(MirrorMapFor(mirror, skeleton, model.rig(), "--mirror-average"));
  return model.Filler();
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
      "device", po::value<std::string>(), "OpenCL device for the model (substring of its name)")(
      "output,o", po::value<std::string>()->default_value("-"),
      "file to write, - for stdout; a .bvh suffix writes BVH, any other a feature stream")(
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
      "... and below this horizontal speed (file units per frame)")(
      "end-correction", po::value<std::string>()->default_value("on"),
      "on: the model's output is shifted to meet the frames it is given (its error at the "
      "start keyframe, the keys and the target, faded in and out across the gap); off: the raw "
      "output")("mirror-average", po::value<std::string>()->default_value("auto"),
                "auto | on | off: also fill every gap mirrored left/right and average the two "
                "fills (twice the model's work; auto: when the rig is left/right symmetric; a "
                "gap with --root is filled once)")(
      "joint-map", po::value<std::string>()->default_value("auto"),
      "for a clip whose skeleton is not the model's: auto (found by joint names, else the "
      "hierarchy) or a file of 'rig_joint slot' lines (docs/retargeting.md)");
  po::positional_options_description positional;
  positional.add("input", 1);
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
  std::vector<Gap> gaps;
  for (const std::string& text : vm["gap"].as<std::vector<std::string>>()) {
    gaps.push_back(ParseGap(text));
  }
  std::vector<int> keys;
  if (vm.count("key"))
    for (const std::string& text : vm["key"].as<std::vector<std::string>>())
      for (int key : ParseKeyList(text)) keys.push_back(key);
  const std::string root_option = vm.count("root") ? vm["root"].as<std::string>() : "";
  if (vm.count("root") && root_option.empty())
    throw Error("--root: expected keep or a BVH file of the same skeleton");
  const std::string foot_lock = vm["foot-lock"].as<std::string>();
  CheckChoice("foot-lock", foot_lock, {"auto", "off"});
  if (vm.count("feet") && foot_lock != "auto") throw Error("--feet needs --foot-lock auto");
  const std::string end_correction = vm["end-correction"].as<std::string>();
  CheckChoice("end-correction", end_correction, {"on", "off"});
  const MirrorMode mirror_average =
      ParseMirrorMode(vm["mirror-average"].as<std::string>(), "--mirror-average");
  ContactThresholds contacts;
  contacts.height = vm["contact-height"].as<double>();
  contacts.speed = vm["contact-speed"].as<double>();
  if (!(contacts.height > 0) || !(contacts.speed > 0))
    throw Error("--contact-height and --contact-speed must be positive");
  const bool control_wanted = !keys.empty() || !root_option.empty() || foot_lock == "auto";
  const bool interp = vm["interp"].as<bool>();
  if (interp && vm.count("model")) throw Error("--interp and --model exclude each other");
  const DefaultModel default_model = DefaultModelPath();
  const std::string model_path =
      interp ? "" : (vm.count("model") ? vm["model"].as<std::string>() : default_model.path);
  const IkMode ik_mode = ParseIkMode(vm["ik"].as<std::string>());
  const std::string input = vm["input"].as<std::string>();
  const std::string output = vm["output"].as<std::string>();
  const std::string source_name = input == "-" ? "<stdin>" : input;
  const std::string format_option =
      vm.count("output-format") ? vm["output-format"].as<std::string>() : "";
  if (!format_option.empty()) ParseClipFormat(format_option);

  const std::string bytes = ReadWholeFile(input);
  const bool bvh_input = LooksLikeBvh(bytes);
  if (!bvh_input && !LooksLikeFeatureStream(bytes)) {
    throw Error(source_name + ": neither a BVH file (HIERARCHY) nor a silk feature stream " +
                "(SILKFEAT)" + (bytes.empty() ? ": the input is empty" : ""));
  }
  const ClipFormat output_format =
      OutputClipFormat(output, format_option, bvh_input ? ClipFormat::kBvh : ClipFormat::kFeat);
  std::unique_ptr<Inbetweener> model;
  if (!interp) {
    if (!vm.count("model") && !std::ifstream(model_path))
      throw Error("no model at " + model_path + default_model.where +
                  ": pass --model FILE (or --interp, or set SILK_MODEL)");
    model = std::make_unique<Inbetweener>(model_path,
                                          vm.count("device") ? vm["device"].as<std::string>() : "");
    model->set_end_correction(end_correction == "on");
  }
  const std::string method = interp ? "interpolation" : "the model " + model_path;
  if (model && (!keys.empty() || !root_option.empty()) && !model->known_mask())
    throw Error(model_path +
                " has no known-mask inputs: it cannot keep keys inside a gap or follow a given "
                "root path (a model fine-tuned with silk train --extra-keys / --known-root can)");
  // The control of the fill: keys, root path, foot lock (checked against the clip below).
  auto make_control = [&](const Skeleton& skeleton, const FeatureRig& rig,
                          const PoseMatrix* clip_poses, const std::vector<Gap>& valid_gaps) {
    FillControl control;
    control.keys = ValidateKeys(keys, valid_gaps);
    if (!root_option.empty()) {
      control.root = true;
      if (root_option != "keep") {
        const Motion other = ParseBvh(ReadWholeFile(root_option), root_option);
        const Skeleton& a = skeleton;
        const Skeleton& b = other.skeleton;
        std::string difference;
        if (a.joint_count() != b.joint_count()) {
          difference = std::to_string(b.joint_count()) + " joints, the input " +
                       std::to_string(a.joint_count());
        } else {
          for (int j = 0; j < a.joint_count() && difference.empty(); ++j)
            if (a.joints[j].name != b.joints[j].name || a.joints[j].parent != b.joints[j].parent)
              difference = "joint " + std::to_string(j) + " is '" + b.joints[j].name +
                           "' there, '" + a.joints[j].name + "' in the input";
        }
        if (!difference.empty())
          throw Error("--root " + root_option + " has another skeleton than the input (" +
                      difference + "): the root path must come from a clip of the same skeleton");
        const PoseMatrix other_poses = PosesOf(other, rig);
        control.root_path = AlignedRootPath(*clip_poses, other_poses, valid_gaps);
        control.root_facing_defined = FacingDefinedFrames(other_poses, rig);
      } else {
        control.root_facing_defined = FacingDefinedFrames(*clip_poses, rig);
      }
    }
    if (foot_lock == "auto") {
      control.feet = vm.count("feet") ? ParseFootJoints(skeleton, vm["feet"].as<std::string>())
                                      : FindFootJoints(skeleton);
      if (control.feet.empty())
        throw Error(
            "--foot-lock auto: no foot joints found by name (LeftFoot, Foot_L, ...): "
            "name them with --feet A,B");
      control.parents = JointParents(skeleton);
      control.contacts = contacts;
    }
    return control;
  };

  // A filled BVH clip to -o: as BVH, or as a feature stream with `rig` (nullptr: detected).
  auto write_motion = [&](const Motion& motion, const FeatureRig* rig) {
    if (output_format == ClipFormat::kBvh) {
      WriteFileAtomically(output, FormatBvh(motion));
      return;
    }
    FeatureClip clip;
    clip.header.skeleton = motion.skeleton;
    clip.header.frame_time = motion.frame_time;
    clip.header.rig = rig ? *rig : DetectFeatureRig(motion);
    clip.poses = PosesOf(motion, clip.header.rig);
    WriteFileAtomically(output, FormatFeatureStream(clip));
  };
  const std::string joint_map_option = vm["joint-map"].as<std::string>();
  std::string mapping;  // the stderr line of a fill through the joint map
  if (bvh_input) {
    Motion motion = ParseBvh(bytes, source_name);
    // A model compares names through JSON; a feature stream stores them as JSON.
    if (!interp || output_format == ClipFormat::kFeat) CheckUtf8Names(motion.skeleton, source_name);
    gaps = ValidateGaps(gaps, motion.frame_count);
    if (model && !SameJointTree(motion.skeleton, model->skeleton())) {
      // Another rig: retargeted onto the model's skeleton, filled there, and mapped back.
      if (!root_option.empty() && root_option != "keep")
        throw Error("--root " + root_option +
                    ": a clip of another rig than the model's takes --root keep only");
      if (vm.count("ik-chains") || vm.count("feet"))
        throw Error(std::string(vm.count("ik-chains") ? "--ik-chains" : "--feet") +
                    " names joints of the model's own rig: not with a clip of another rig");
      if (!(motion.fps() >= kMinFramesPerSecond))
        throw Error(source_name + ": " + std::to_string(motion.fps()) + " fps is below the " +
                    std::to_string(static_cast<int>(kMinFramesPerSecond)) +
                    " fps silk fills at");
      JointMap input_map;
      try {
        input_map = joint_map_option == "auto" ? FindJointMap(motion)
                                               : ReadJointMapFile(joint_map_option, motion);
      } catch (const Error& e) {
        // A map file's errors name the file and line already; the clip's name the rig.
        if (joint_map_option != "auto") throw;
        throw Error(source_name + ": " + e.what());
      }
      const RigProfile model_profile = ModelRigProfile(*model);
      // The rig is profiled from the frames the fill keeps, so that what lies inside the gaps
      // does not change it.
      std::vector<std::pair<int, int>> gap_frames;
      for (const Gap& gap : gaps) gap_frames.emplace_back(gap.a, gap.b);
      const std::vector<char> given = GivenFrames(motion.frame_count, gap_frames, keys);
      const RigBridge bridge(ProfileOfMotion(motion, input_map, &given), model_profile,
                             ModelFramesPerSecond(*model));
      const Skeleton& model_skeleton = model->skeleton();
      ThroughMapControl control;
      control.keys = ValidateKeys(keys, gaps);
      control.root_keep = root_option == "keep";
      control.foot_lock = foot_lock == "auto";
      control.contacts = contacts;
      FillMotionThroughMap(&motion, bridge, model->rig(), gaps,
                           ModelFiller(*model, model_skeleton, model->rig(), mirror_average),
                           FindIkChains(model_skeleton, ik_mode), control);
      mapping = DescribeMapping(input_map, motion.skeleton, model_profile.map, model_skeleton);
      write_motion(motion, nullptr);
    } else {
      const std::vector<IkChain> chains =
          vm.count("ik-chains") ? ParseIkChains(motion.skeleton, vm["ik-chains"].as<std::string>())
                                : FindIkChains(motion.skeleton, ik_mode);
      const bool need_rig = !interp || output_format == ClipFormat::kFeat || control_wanted;
      // Poses for a model are computed with the rig it was trained with.
      const FeatureRig rig = model      ? model->rig()
                             : need_rig ? DetectFeatureRig(motion)
                                        : FeatureRig{};
      if (foot_lock == "auto" && chains.empty())
        throw Error(
            "--foot-lock auto pins the feet through the leg IK: it needs --ik legs or "
            "limbs (or --ik-chains) for BVH input");
      if (control_wanted) {
        const PoseMatrix clip_poses = root_option.empty() ? PoseMatrix() : PosesOf(motion, rig);
        const FillControl control = make_control(motion.skeleton, rig, &clip_poses, gaps);
        const PoseFiller filler = interp ? InterpolationFiller()
                                         : ModelFiller(*model, motion.skeleton, rig, mirror_average);
        FillMotion(&motion, rig, gaps, filler, chains, control);
      } else if (interp) {
        InterpolateMotionGaps(&motion, gaps);
      } else {
        FillMotion(&motion, rig, gaps, ModelFiller(*model, motion.skeleton, rig, mirror_average),
                   chains);
      }
      write_motion(motion, &rig);
    }
  } else {
    FeatureClip clip = ParseFeatureStream(bytes, source_name);
    gaps = ValidateGaps(gaps, static_cast<int>(clip.poses.rows()));
    const Skeleton& skeleton = clip.header.skeleton;
    if (model && !SameJointTree(skeleton, model->skeleton()))
      throw Error(source_name +
                  ": a feature stream of another skeleton than the model's: fill its BVH (silk "
                  "fill maps a BVH clip of another rig onto the model's) or silk retarget it first");
    const std::vector<IkChain> chains =
        vm.count("ik-chains") ? ParseIkChains(skeleton, vm["ik-chains"].as<std::string>())
                              : FindIkChains(skeleton, ik_mode);
    const PoseFiller filler = interp
                                  ? InterpolationFiller()
                                  : ModelFiller(*model, skeleton, clip.header.rig, mirror_average);
    const FillControl control = make_control(skeleton, clip.header.rig, &clip.poses, gaps);
    FillPoses(&clip.poses, 1.0 / clip.header.frame_time, gaps, filler, control);
    if (output_format == ClipFormat::kFeat) {
      WriteFileAtomically(output, FormatFeatureStream(clip));
    } else {
      ReconstructOptions reconstruct;
      reconstruct.ik_chains = chains;
      WriteFileAtomically(output, FormatBvh(MotionOfPoses(clip.poses, skeleton,
                                                          clip.header.frame_time, reconstruct)));
    }
  }
  std::string extras;
  if (!keys.empty()) {
    extras += std::string(keys.size() == 1 ? "key" : "keys");
    for (size_t i = 0; i < keys.size(); ++i) extras += (i ? ", " : " ") + std::to_string(keys[i]);
  }
  if (!root_option.empty())
    extras += std::string(extras.empty() ? "" : "; ") + "root path from " +
              (root_option == "keep" ? std::string("the input") : root_option);
  if (foot_lock == "auto") extras += std::string(extras.empty() ? "" : "; ") + "feet locked";
  if (!mapping.empty()) std::cerr << "silk fill: " << mapping << "\n";
  std::cerr << "silk fill: " << Summary(gaps, method) << (extras.empty() ? "" : " (" + extras + ")")
            << "\n";
  return 0;
}

const Registration kRegistration{"fill", "generate the frames of gaps (model or interpolation)",
                                 &Run};

}  // namespace

}  // namespace silk::cli
