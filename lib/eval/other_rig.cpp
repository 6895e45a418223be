#include "lib/eval/other_rig.h"

#include <algorithm>
#include <cmath>

#include "dataio/bvh.h"
#include "dataio/fk.h"
#include "dataio/ik.h"
#include "dataio/retarget.h"
#include "lib/fill/fill_clip.h"
#include "lib/fill/inbetweener.h"
#include "lib/fill/through_map.h"
#include "lib/util/error.h"
#include "lib/windows/gaps.h"

namespace silk {

namespace {

Motion CutFrames(const Motion& motion, int first, int count) {
  Motion part;
  part.skeleton = motion.skeleton;
  part.frame_time = motion.frame_time;
  part.frame_count = count;
  const int channels = motion.skeleton.channel_count();
  part.values.assign(motion.frame(first), motion.frame(first) + static_cast<size_t>(count) * channels);
  return part;
}

// Sum over the gap's missing frames and every joint of the distance from the truth.
double GapError(const Motion& truth, const Motion& filled, const Gap& gap) {
  double sum = 0;
  for (int f = gap.a + 1; f < gap.b; ++f) {
    const GlobalPose t = GlobalPoseOf(truth, f);
    const GlobalPose p = GlobalPoseOf(filled, f);
    for (size_t j = 0; j < t.position.size(); ++j) sum += (t.position[j] - p.position[j]).norm();
  }
  return sum;
}

}  // namespace

OtherRigEval EvaluateOnOtherRig(const std::vector<std::string>& files, const FillMethod& method,
                                const std::string& model_name,
                                const OtherRigEvalOptions& options) {
  if (!method.model) throw Error("silk eval: scoring another rig needs a model");
  Inbetweener& model = *method.model;
  if (files.empty()) throw Error("silk eval: no BVH file to score");
  OtherRigEval result;
  result.methods = {{"zero-velocity", {}}, {"interpolation", {}}, {model_name, {}}};
  if (options.foot_lock) result.methods.push_back({model_name + " + foot-lock", {}});
  const size_t method_count = result.methods.size();
  const size_t lengths = options.lengths.size();
  std::vector<std::vector<double>> sum(method_count, std::vector<double>(lengths, 0.0));
  std::vector<double> count(lengths, 0.0);
  const RigProfile model_profile = ModelRigProfile(model);
  const double model_fps = ModelFramesPerSecond(model);
  const Skeleton& model_skeleton = model.skeleton();
  for (const std::string& path : files) {
    const Motion motion = ReadBvhFile(path);
    if (!(motion.fps() >= kMinFramesPerSecond))
      throw Error(path + ": " + std::to_string(motion.fps()) + " fps is below the " +
                  std::to_string(static_cast<int>(kMinFramesPerSecond)) + " fps silk fills at");
    const JointMap map = options.joint_map.empty() ? FindJointMap(motion)
                                                   : ReadJointMapFile(options.joint_map, motion);
    if (result.files == 0)
      result.mapping = DescribeMapping(map, motion.skeleton, model_profile.map, model_skeleton);
    const double ratio = FramesPerFrame(motion.fps(), model_fps);
    const int window = static_cast<int>(std::lround(options.window * ratio));
    const int offset = std::max(1, static_cast<int>(std::lround(options.offset * ratio)));
    const int a = static_cast<int>(std::ceil((kContextFrames - 1) * ratio - 1e-9));
    int windows = 0;
    for (int start = 0; start + window <= motion.frame_count; start += offset) {
      const Motion truth = CutFrames(motion, start, window);
      for (size_t l = 0; l < lengths; ++l) {
        const int b = a + static_cast<int>(std::lround((options.lengths[l] + 1) * ratio));
        if (b >= window) throw Error("silk eval: transition length " +
                                     std::to_string(options.lengths[l]) + " does not fit the window");
        const Gap gap{a, b};
        Motion zero = truth;
        for (int f = a + 1; f < b; ++f)
          std::copy(truth.frame(a), truth.frame(a) + truth.skeleton.channel_count(), zero.frame(f));
        Motion interp = truth;
        InterpolateMotionGaps(&interp, {gap});
        // As silk fill profiles the clip: from its frames outside this gap.
        const std::vector<char> given =
            GivenFrames(motion.frame_count, {{start + a, start + b}}, {});
        const RigProfile profile = ProfileOfMotion(motion, map, &given);
        // The request silk fill makes for this gap (the take's profile: see above).
        FillRequest request;
        request.clip_name = path;
        request.gaps = {gap};
        request.input_profile = &profile;
        Motion filled = truth;
        FillClip(&filled, request, method);
        sum[0][l] += GapError(truth, zero, gap);
        sum[1][l] += GapError(truth, interp, gap);
        sum[2][l] += GapError(truth, filled, gap);
        if (options.foot_lock) {
          Motion locked = truth;
          request.foot_lock = true;
          FillClip(&locked, request, method);
          sum[3][l] += GapError(truth, locked, gap);
        }
        count[l] += static_cast<double>(b - a - 1) * motion.skeleton.joint_count();
      }
      ++windows;
    }
    result.windows += windows;
    ++result.files;
    if (options.progress)
      options.progress(std::to_string(result.files) + "/" + std::to_string(files.size()) + " " +
                       path.substr(path.find_last_of('/') + 1));
  }
  if (result.windows == 0)
    throw Error("silk eval: no clip is long enough for one window of " +
                std::to_string(options.window) + " frames at the model's frame rate");
  for (size_t m = 0; m < method_count; ++m)
    for (size_t l = 0; l < lengths; ++l) result.methods[m].error.push_back(sum[m][l] / count[l]);
  return result;
}

}  // namespace silk
