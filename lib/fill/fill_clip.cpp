#include "lib/fill/fill_clip.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <utility>

#include "dataio/features.h"
#include "dataio/fk.h"
#include "dataio/joint_map.h"
#include "dataio/reconstruct.h"
#include "lib/fill/inbetweener.h"
#include "lib/fill/through_map.h"
#include "lib/util/error.h"

namespace silk {

PoseMatrix AlignedRootPath(const PoseMatrix& clip_poses, const PoseMatrix& other_poses,
                           const std::vector<Gap>& gaps) {
  PoseMatrix path = clip_poses.leftCols(4);
  for (const Gap& gap : gaps) {
    if (gap.b >= other_poses.rows())
      throw Error("--root: the path's clip has " + std::to_string(other_poses.rows()) +
                  " frames, gap " + GapName(gap) + " needs frames up to " + std::to_string(gap.b));
    // The rigid move about world Y that takes the other clip's frame a onto the clip's: each
    // frame in the other frame a's ground frame, put into the clip frame a's.
    const GroundFrame clip_a = GroundFrame::OfPose(clip_poses.row(gap.a).data());
    const GroundFrame other_a = GroundFrame::OfPose(other_poses.row(gap.a).data());
    for (int f = gap.a + 1; f < gap.b; ++f) {
      const GroundFrame other_f = GroundFrame::OfPose(other_poses.row(f).data());
      const Vec3 world = clip_a.ToWorld(other_a.yaw.transpose() * (other_f.origin - other_a.origin));
      path(f, 0) = world.x();
      path(f, 1) = world.z();
      const double theta = other_f.theta - other_a.theta + clip_a.theta;
      path(f, 2) = std::cos(theta);
      path(f, 3) = std::sin(theta);
    }
  }
  return path;
}

void LockFeet(const GapWindow& window, const std::vector<int>& feet,
              const std::vector<int>& parents, const ContactThresholds& thresholds,
              PoseMatrix* generated, int blend) {
  const int joints = window.joints;
  const int rows = static_cast<int>(window.poses.rows());
  const int first_missing = kContextFrames, end_missing = window.target_row();
  auto pose_row = [&](int r) -> const double* {
    return r >= first_missing && r < end_missing ? generated->row(r - first_missing).data()
                                                 : window.poses.row(r).data();
  };
  auto is_generated = [&](int r) {
    return r >= first_missing && r < end_missing && !window.is_key_row(r);
  };
  for (int foot : feet) {
    if (foot < 0 || foot >= joints) continue;
    std::vector<Vec3> world(rows);
    for (int r = 0; r < rows; ++r) world[r] = WorldJointPosition(pose_row(r), joints, foot);
    std::vector<char> contact = DetectContacts(world, thresholds);
    for (int r = 1; r < rows; ++r)
      if (is_generated(r))
        contact[r] = world[r].y() < thresholds.height &&
                     std::hypot(world[r].x() - world[r - 1].x(), world[r].z() - world[r - 1].z()) <
                         thresholds.generated_speed;
    // A given frame's planted foot stays planted in the generated frames next to it while the
    // generated foot is low and near.
    for (int k = window.anchor_row(); k <= window.target_row(); ++k) {
      if (is_generated(k) || !contact[k]) continue;
      for (int step : {-1, 1})
        for (int r = k + step;
             r > window.anchor_row() && r < window.target_row() && is_generated(r); r += step) {
          if (world[r].y() >= thresholds.height ||
              std::hypot(world[r].x() - world[k].x(), world[r].z() - world[k].z()) >=
                  thresholds.pin_radius)
            break;
          contact[r] = 1;
        }
    }
    // The world offset of each row's foot, and its weight (1 inside a pinned run).
    std::vector<Vec3> offset(rows, Vec3::Zero());
    std::vector<double> weight(rows, 0.0);
    std::vector<char> pinned(rows, 0);
    struct Edge {
      int row;
      Vec3 offset;
    };
    std::vector<Edge> edges;  // the first and last generated row of each pinned run
    for (int r = window.anchor_row(); r <= window.target_row();) {
      if (!contact[r]) {
        ++r;
        continue;
      }
      int end = r;
      while (end + 1 <= window.target_row() && contact[end + 1]) ++end;
      std::vector<int> known;
      Vec3 mean = Vec3::Zero();
      int count = 0;
      for (int k = r; k <= end; ++k) {
        if (is_generated(k)) {
          mean += world[k];
          ++count;
        } else {
          known.push_back(k);
        }
      }
      if (count > 0) {
        mean /= count;
        int first_gen = -1, last_gen = -1;
        for (int k = r; k <= end; ++k) {
          if (!is_generated(k)) continue;
          Vec3 pin = mean;
          int best = rows + 1;
          for (int q : known)
            if (std::abs(q - k) < best) {
              best = std::abs(q - k);
              pin = world[q];
            }
          offset[k] = pin - world[k];
          weight[k] = 1.0;
          pinned[k] = 1;
          if (first_gen < 0) first_gen = k;
          last_gen = k;
        }
        edges.push_back({first_gen, offset[first_gen]});
        edges.push_back({last_gen, offset[last_gen]});
      }
      r = end + 1;
    }
    // Ease in and out: a generated row d frames from a run's edge takes the edge's offset
    // scaled by 1 - d / (blend + 1) (the nearest edge wins).
    for (int r = 0; r < rows; ++r) {
      if (!is_generated(r) || pinned[r]) continue;
      int best = blend + 1;
      for (const Edge& edge : edges) {
        const int d = std::abs(edge.row - r);
        if (d < best) {
          best = d;
          offset[r] = edge.offset;
        }
      }
      if (best <= blend) weight[r] = 1.0 - static_cast<double>(best) / (blend + 1);
    }
    // Joints that move with the foot: it and its descendants.
    std::vector<char> moves(joints, 0);
    moves[foot] = 1;
    for (int j = 0; j < static_cast<int>(parents.size()) && j < joints; ++j)
      if (parents[j] >= 0 && moves[parents[j]]) moves[j] = 1;
    for (int r = first_missing; r < end_missing; ++r) {
      if (!is_generated(r) || weight[r] == 0.0) continue;
      double* pose = generated->row(r - first_missing).data();
      const Vec3 d = weight[r] * offset[r];
      // World offset -> root space, the inverse of WorldJointPosition's turn.
      const Vec3 local = GroundFrame::OfPose(pose).yaw.transpose() * d;
      for (int j = 0; j < joints; ++j) {
        if (!moves[j]) continue;
        double* p = pose + PosePositionOffset() + 3 * j;
        p[0] += local.x();
        p[1] += local.y();
        p[2] += local.z();
      }
    }
  }
}

namespace {

// ApplyKnownRows and LockFeet on every checked filler output.
void ApplyControl(const std::vector<GapWindow>& windows, const FillControl& control,
                  std::vector<PoseMatrix>* generated) {
  for (size_t i = 0; i < windows.size(); ++i) {
    ApplyKnownRows(windows[i], &(*generated)[i]);
    if (!control.feet.empty())
      LockFeet(windows[i], control.feet, control.parents, control.contacts, &(*generated)[i]);
  }
}

}  // namespace

void FillPoses(PoseMatrix* poses, double fps, const std::vector<Gap>& gaps,
               const PoseFiller& filler, const FillControl& control) {
  const std::vector<GapWindow> windows = GapWindowsOf(*poses, fps, gaps, control);
  std::vector<PoseMatrix> generated(windows.size());
  filler(windows, &generated);
  for (size_t i = 0; i < windows.size(); ++i) {
    const Gap& gap = windows[i].gap;
    if (generated[i].rows() != gap.missing() || generated[i].cols() != poses->cols()) {
      throw Error("fill: the filler returned " + std::to_string(generated[i].rows()) + "x" +
                  std::to_string(generated[i].cols()) + " poses for gap " + GapName(gap) +
                  ", expected " + std::to_string(gap.missing()) + "x" +
                  std::to_string(poses->cols()));
    }
    if (!generated[i].allFinite()) {
      throw Error("fill: the filler returned a non-finite value for gap " + GapName(gap));
    }
  }
  ApplyControl(windows, control, &generated);
  for (size_t i = 0; i < windows.size(); ++i) {
    const Gap& gap = windows[i].gap;
    // Keys are left as they are (bit for bit).
    for (int m = 0; m < gap.missing(); ++m)
      if (!windows[i].is_key_row(kContextFrames + m))
        poses->row(gap.a + 1 + m) = generated[i].row(m);
  }
}

void FillMotions(const std::vector<MotionFill>& fills, const PoseFiller& filler) {
  std::vector<GapWindow> windows;
  std::vector<size_t> first_window;  // of each fill in `windows`
  for (const MotionFill& fill : fills) {
    first_window.push_back(windows.size());
    for (GapWindow& window : GapWindowsOf(*fill.motion, fill.rig, fill.gaps, fill.control))
      windows.push_back(std::move(window));
  }
  std::vector<PoseMatrix> generated(windows.size());
  filler(windows, &generated);
  // Check everything before changing a motion, so that a failure leaves them as they were.
  for (size_t k = 0; k < fills.size(); ++k) {
    const int pose_size = PoseSize(fills[k].motion->skeleton.joint_count());
    const size_t end = k + 1 < fills.size() ? first_window[k + 1] : windows.size();
    for (size_t i = first_window[k]; i < end; ++i) {
      const Gap& gap = windows[i].gap;
      if (generated[i].rows() != gap.missing() || generated[i].cols() != pose_size) {
        throw Error("fill: the filler returned " + std::to_string(generated[i].rows()) + "x" +
                    std::to_string(generated[i].cols()) + " poses for gap " + GapName(gap) +
                    ", expected " + std::to_string(gap.missing()) + "x" +
                    std::to_string(pose_size));
      }
      if (!generated[i].allFinite()) {
        throw Error("fill: the filler returned a non-finite value for gap " + GapName(gap));
      }
    }
  }
  for (size_t k = 0; k < fills.size(); ++k) {
    const MotionFill& fill = fills[k];
    Motion* motion = fill.motion;
    const int channels = motion->skeleton.channel_count();
    const size_t end = k + 1 < fills.size() ? first_window[k + 1] : windows.size();
    for (size_t i = first_window[k]; i < end; ++i) {
      ApplyKnownRows(windows[i], &generated[i]);
      if (!fill.control.feet.empty())
        LockFeet(windows[i], fill.control.feet, fill.control.parents, fill.control.contacts,
                 &generated[i]);
      const Gap& gap = windows[i].gap;
      ReconstructOptions options;
      options.ik_chains = fill.ik_chains;
      options.seed_channels.assign(motion->frame(gap.a), motion->frame(gap.a) + channels);
      const Motion part =
          MotionOfPoses(generated[i], motion->skeleton, motion->frame_time, options);
      // Key frames keep their channel values exactly.
      for (int m = 0; m < gap.missing(); ++m)
        if (!windows[i].is_key_row(kContextFrames + m))
          std::copy(part.frame(m), part.frame(m) + channels, motion->frame(gap.a + 1 + m));
    }
  }
}

void FillMotion(Motion* motion, const FeatureRig& rig, const std::vector<Gap>& gaps,
                const PoseFiller& filler, const std::vector<IkChain>& ik_chains,
                const FillControl& control) {
  FillMotions({MotionFill{motion, rig, gaps, ik_chains, control}}, filler);
}

namespace {

bool WantsControl(const FillRequest& request) {
  return !request.keys.empty() || request.root != RootSource::kGenerated || request.foot_lock;
}

void CheckMethod(const FillRequest& request, const FillMethod& method) {
  if (method.model && (!request.keys.empty() || request.root != RootSource::kGenerated) &&
      !method.model->known_mask())
    throw Error(method.model->path() +
                " has no known-mask inputs: it cannot keep keys inside a gap or follow a given "
                "root path (a model fine-tuned with silk train --extra-keys / --known-root can)");
  if (request.root == RootSource::kClip && !request.root_clip)
    throw Error("fill: a root path from another clip needs that clip");
}

// The FillControl of a request on a clip of `skeleton` whose poses (with `rig`) are
// `clip_poses` (read only for a root path), against validated gaps.
FillControl ControlOf(const FillRequest& request, const Skeleton& skeleton, const FeatureRig& rig,
                      const PoseMatrix& clip_poses, const std::vector<Gap>& gaps) {
  FillControl control;
  control.keys = ValidateKeys(request.keys, gaps);
  if (request.root == RootSource::kClip) {
    control.root = true;
    const Motion& other = *request.root_clip;
    const std::string mismatch =
        SkeletonMismatch("--root " + request.root_clip_name, other.skeleton, "the input", skeleton);
    if (!mismatch.empty())
      throw Error(mismatch + " (the root path must come from a clip of the same skeleton)");
    const PoseMatrix other_poses = PosesOf(other, rig);
    control.root_path = AlignedRootPath(clip_poses, other_poses, gaps);
    control.root_facing_defined = FacingDefinedFrames(other_poses, rig);
  } else if (request.root == RootSource::kKeep) {
    control.root = true;
    control.root_facing_defined = FacingDefinedFrames(clip_poses, rig);
  }
  if (request.foot_lock) {
    control.feet = request.feet.empty() ? FindFootJoints(skeleton)
                                        : ParseFootJoints(skeleton, request.feet);
    if (control.feet.empty())
      throw Error(
          "--foot-lock auto: no foot joints found by name (LeftFoot, Foot_L, ...): "
          "name them with --feet A,B");
    control.parents = JointParents(skeleton);
    control.contacts = request.contacts;
  }
  return control;
}

// The method's filler for clips of `skeleton` with poses of `rig`: the model checked against
// them, with its end correction and mirror average as the method asks.
PoseFiller FillerOf(const FillMethod& method, const Skeleton& skeleton, const FeatureRig& rig) {
  if (method.model) {
    method.model->CheckInput(skeleton, rig);
    method.model->set_end_correction(method.end_correction);
    method.model->set_interpolation_blend(method.interpolation_blend);
    method.model->set_mirror_average(
        MirrorMapFor(method.mirror_average, skeleton, method.model->rig(), "--mirror-average"));
    return method.model->Filler();
  }
  return method.filler ? method.filler : InterpolationFiller();
}

// A clip of another rig than the model's: retargeted onto the model's skeleton, filled there,
// and mapped back (lib/fill/through_map.h).
FillReport FillThroughMap(Motion* motion, const FillRequest& request, const FillMethod& method,
                          const std::string& name) {
  Inbetweener& model = *method.model;
  FillReport report;
  if (!(motion->fps() >= kMinFramesPerSecond))
    throw Error(name + ": " + std::to_string(motion->fps()) + " fps is below the " +
                std::to_string(static_cast<int>(kMinFramesPerSecond)) + " fps silk fills at");
  // The model's 10 context frames at its rate span this many of the clip's own frames.
  const double ratio = FramesPerFrame(motion->fps(), ModelFramesPerSecond(model));
  const int context = static_cast<int>(std::ceil((kContextFrames - 1) * ratio - 1e-9)) + 1;
  report.gaps = ValidateGaps(request.gaps, motion->frame_count, context);
  if (request.root == RootSource::kClip)
    throw Error("--root " + request.root_clip_name +
                ": a clip of another rig than the model's takes --root keep only");
  if (!request.ik_chains.empty() || !request.feet.empty())
    throw Error(std::string(!request.ik_chains.empty() ? "--ik-chains" : "--feet") +
                " names joints of the model's own rig: not with a clip of another rig");
  JointMap input_map;
  if (request.input_profile) {
    input_map = request.input_profile->map;
  } else try {
    input_map = request.joint_map == "auto" ? FindJointMap(*motion)
                                            : ReadJointMapFile(request.joint_map, *motion);
  } catch (const Error& e) {
    // A map file's errors name the file and line already; the clip's name the rig.
    if (request.joint_map != "auto") throw;
    throw Error(name + ": " + e.what());
  }
  const RigProfile model_profile = ModelRigProfile(model);
  RigProfile input_profile;
  if (request.input_profile) {
    input_profile = *request.input_profile;
  } else {
    // The rig is profiled from the frames the fill keeps, so that what lies inside the gaps
    // does not change it.
    std::vector<std::pair<int, int>> gap_frames;
    for (const Gap& gap : report.gaps) gap_frames.emplace_back(gap.a, gap.b);
    const std::vector<char> given = GivenFrames(motion->frame_count, gap_frames, request.keys);
    input_profile = ProfileOfMotion(*motion, input_map, &given);
  }
  const RigBridge bridge(input_profile, model_profile, ModelFramesPerSecond(model));
  const Skeleton& model_skeleton = model.skeleton();
  ThroughMapControl control;
  control.keys = ValidateKeys(request.keys, report.gaps);
  control.root_keep = request.root == RootSource::kKeep;
  control.foot_lock = request.foot_lock;
  control.contacts = request.contacts;
  FillMotionThroughMap(motion, bridge, model.rig(), report.gaps,
                       FillerOf(method, model_skeleton, model.rig()),
                       FindIkChains(model_skeleton, request.ik), control);
  report.mapping = DescribeMapping(input_map, motion->skeleton, model_profile.map, model_skeleton);
  return report;
}

}  // namespace

std::vector<IkChain> IkChainsOf(const Skeleton& skeleton, const FillRequest& request) {
  return request.ik_chains.empty() ? FindIkChains(skeleton, request.ik)
                                   : ParseIkChains(skeleton, request.ik_chains);
}

FillReport FillClip(Motion* motion, const FillRequest& request, const FillMethod& method) {
  if (method.model && !SameJointTree(motion->skeleton, method.model->skeleton())) {
    // A model compares names through JSON.
    CheckUtf8Names(motion->skeleton, request.clip_name);
    CheckMethod(request, method);
    return FillThroughMap(motion, request, method, request.clip_name);
  }
  return FillClips({motion}, {request}, method).at(0);
}

std::vector<FillReport> FillClips(const std::vector<Motion*>& motions,
                                  const std::vector<FillRequest>& requests,
                                  const FillMethod& method) {
  if (motions.size() != requests.size())
    throw Error("fill: " + std::to_string(motions.size()) + " clips but " +
                std::to_string(requests.size()) + " requests");
  // Everything is checked before any clip changes: FillMotions checks the filler's output
  // before it writes, and the interpolated clips are filled after it.
  std::vector<FillReport> reports(motions.size());
  std::vector<MotionFill> fills;
  std::vector<size_t> interpolated;  // clips filled by InterpolateMotionGaps
  PoseFiller filler;
  for (size_t k = 0; k < motions.size(); ++k) {
    const FillRequest& request = requests[k];
    CheckMethod(request, method);
    Motion& motion = *motions[k];
    reports[k].gaps = ValidateGaps(request.gaps, motion.frame_count);
    // A model compares names through JSON.
    if (method.model) CheckUtf8Names(motion.skeleton, request.clip_name);
    const std::vector<IkChain> chains = IkChainsOf(motion.skeleton, request);
    if (request.foot_lock && chains.empty())
      throw Error(
          "--foot-lock auto pins the feet through the leg IK: it needs --ik legs or "
          "limbs (or --ik-chains) for BVH input");
    if (!method.model && !method.filler && !WantsControl(request)) {
      interpolated.push_back(k);
      continue;
    }
    // Poses for a model are computed with the rig it was trained with.
    const FeatureRig rig = method.model        ? method.model->rig()
                           : method.filler_rig ? *method.filler_rig
                                               : DetectFeatureRig(motion);
    const PoseMatrix clip_poses =
        request.root == RootSource::kGenerated ? PoseMatrix() : PosesOf(motion, rig);
    MotionFill fill{&motion, rig, reports[k].gaps, chains,
                    ControlOf(request, motion.skeleton, rig, clip_poses, reports[k].gaps)};
    if (!filler) filler = FillerOf(method, motion.skeleton, rig);
    else if (method.model) method.model->CheckInput(motion.skeleton, rig);
    fills.push_back(std::move(fill));
  }
  if (!fills.empty()) FillMotions(fills, filler);
  for (size_t k : interpolated) InterpolateMotionGaps(motions[k], reports[k].gaps);
  return reports;
}

FillReport FillClip(FeatureClip* clip, const FillRequest& request, const FillMethod& method) {
  const Skeleton& skeleton = clip->header.skeleton;
  FillReport report;
  report.gaps = ValidateGaps(request.gaps, static_cast<int>(clip->poses.rows()));
  if (method.model && !SameJointTree(skeleton, method.model->skeleton()))
    throw Error(request.clip_name +
                ": a feature stream of another skeleton than the model's: fill its BVH (silk "
                "fill maps a BVH clip of another rig onto the model's) or silk retarget it first");
  CheckMethod(request, method);
  const FillControl control =
      ControlOf(request, skeleton, clip->header.rig, clip->poses, report.gaps);
  FillPoses(&clip->poses, 1.0 / clip->header.frame_time, report.gaps,
            FillerOf(method, skeleton, clip->header.rig), control);
  return report;
}

}  // namespace silk
