// silk bvh2feat: a BVH clip as a feature stream of root-space poses (docs/formats.md).

#include <iostream>
#include <string>

#include "cli/command.h"
#include "cli/options.h"
#include "dataio/bvh.h"
#include "dataio/feature_stream.h"
#include "dataio/features.h"
#include "lib/util/error.h"

namespace silk::cli {

namespace {

namespace po = boost::program_options;

int Run(const Args& args) {
  po::options_description options("options");
  options.add_options()("input", po::value<std::string>()->default_value("-"),
                        "BVH file to read, - for stdin")(
      "pelvis", po::value<std::string>(),
      "joint that carries the trajectory (default: found by name: Hips, pelvis, ...)")(
      "forward", po::value<std::string>(),
      "pelvis-local forward axis, one of +X -X +Y -Y +Z -Z (default: detected over the clip)");
  AddOutputOption(options, "feature stream to write, - (the default) for stdout");
  po::positional_options_description positional;
  positional.add("input", 1);
  po::variables_map vm;
  if (!ParseOrHelp(args, "bvh2feat", "[IN.bvh|-] [-o OUT|-] [--pelvis NAME] [--forward AXIS]",
                   "Writes the root-space pose features of every frame of a BVH clip as a silk "
                   "feature stream, carrying the whole skeleton so that feat2bvh can rebuild it.",
                   options, positional, vm)) {
    return 0;
  }
  const std::string input = vm["input"].as<std::string>(), output = OutputOption(vm, "-");
  const Motion motion = ReadBvhFile(input);
  CheckUtf8Names(motion.skeleton, input == "-" ? "<stdin>" : input);
  FeatureRig rig;
  if (vm.count("pelvis")) {
    const std::string name = vm["pelvis"].as<std::string>();
    const int pelvis = motion.skeleton.find(name);
    if (pelvis < 0) throw Error("--pelvis: " + input + " has no joint '" + name + "'");
    rig.pelvis = pelvis;
    if (!vm.count("forward")) rig = DetectFeatureRig(motion, pelvis);
  } else if (vm.count("forward")) {
    rig.pelvis = FindPelvisJoint(motion.skeleton);
    if (rig.pelvis < 0)
      throw Error(input + ": no pelvis joint found by name; give it with --pelvis NAME");
  } else {
    rig = DetectFeatureRig(motion);
  }
  if (vm.count("forward")) rig.forward = ParseForwardAxis(vm["forward"].as<std::string>());
  FeatureClip clip;
  clip.header.skeleton = motion.skeleton;
  clip.header.frame_time = motion.frame_time;
  clip.header.rig = rig;
  clip.poses = PosesOf(motion, rig);
  WriteFeatureStreamFile(output, clip);
  return 0;
}

const Registration kRegistration{"bvh2feat", "BVH -> feature stream (root-space poses)", &Run};

}  // namespace

}  // namespace silk::cli
