// silk feat2bvh: a feature stream back to BVH with the source skeleton, through analytic IK.

#include <string>

#include "cli/command.h"
#include "cli/options.h"
#include "dataio/bvh.h"
#include "dataio/feature_stream.h"
#include "dataio/ik.h"
#include "dataio/reconstruct.h"
#include "lib/util/error.h"

namespace silk::cli {

namespace {

namespace po = boost::program_options;

int Run(const Args& args) {
  po::options_description options("options");
  options.add_options()("input", po::value<std::string>()->default_value("-"),
                        "feature stream to read, - for stdin")(
      "ik", po::value<std::string>()->default_value("legs"),
      "two-bone IK on none, legs (hip-knee-ankle) or limbs (also shoulder-elbow-wrist)")(
      "ik-chains", po::value<std::string>(),
      "explicit IK chains by joint name, \"A,B,C;D,E,F\" (replaces --ik's chains)");
  AddOutputOption(options, "BVH file to write, - (the default) for stdout");
  po::positional_options_description positional;
  positional.add("input", 1);
  po::variables_map vm;
  if (!ParseOrHelp(args, "feat2bvh",
                   "[IN|-] [-o OUT.bvh|-] [--ik none|legs|limbs] [--ik-chains A,B,C;...]",
                   "Rebuilds a BVH clip with the stream's own skeleton: world rotations from the "
                   "6D, analytic two-bone IK so that feet (and hands) reach their predicted "
                   "positions, local Euler angles in each joint's channel order.",
                   options, positional, vm)) {
    return 0;
  }
  const std::string output = OutputOption(vm, "-");
  const IkMode mode = ParseIkMode(vm["ik"].as<std::string>());
  const FeatureClip clip = ReadFeatureStreamFile(vm["input"].as<std::string>());
  ReconstructOptions reconstruct;
  reconstruct.ik_chains =
      vm.count("ik-chains") ? ParseIkChains(clip.header.skeleton, vm["ik-chains"].as<std::string>())
                            : FindIkChains(clip.header.skeleton, mode);
  const Motion motion =
      MotionOfPoses(clip.poses, clip.header.skeleton, clip.header.frame_time, reconstruct);
  WriteBvhFile(output, motion);
  return 0;
}

const Registration kRegistration{"feat2bvh", "feature stream -> BVH through analytic IK", &Run};

}  // namespace

}  // namespace silk::cli
