#pragma once

// Filling the gaps of a clip (docs/fill.md): the one request-to-result call that `silk fill`,
// `silk eval`'s model rows and the Blender add-on (through `silk fill`) go through, and the
// steps it is made of: the root path of another clip, the foot lock, and the splicing of
// generated poses into a feature clip or a BVH motion. Frames outside the gaps are never
// touched; keys stay bit for bit.

#include <optional>
#include <string>
#include <vector>

#include "dataio/feature_stream.h"
#include "dataio/ik.h"
#include "dataio/mirror.h"
#include "dataio/retarget.h"
#include "dataio/skeleton.h"
#include "lib/windows/contacts.h"
#include "lib/windows/gaps.h"

namespace silk {

class Inbetweener;

// Where the root's trajectory inside the gaps comes from.
enum class RootSource {
  kGenerated,  // the filler's (the default)
  kKeep,       // the input's own (--root keep)
  kClip,       // another clip of the same skeleton, moved to start at each gap's frame a
};

// What the animator asks for: the gaps, and what to keep inside them.
struct FillRequest {
  std::string clip_name = "<clip>";  // the clip in messages (a path, "<stdin>")
  std::vector<Gap> gaps;  // checked against the clip (ValidateGaps)
  std::vector<int> keys;  // frames kept exactly, each strictly inside a gap (ValidateKeys)
  RootSource root = RootSource::kGenerated;
  const Motion* root_clip = nullptr;  // with kClip
  std::string root_clip_name;         // with kClip: its name in messages
  bool foot_lock = false;             // pin planted feet (LockFeet)
  std::string feet;                   // foot joints by name, comma-separated ("": FindFootJoints)
  ContactThresholds contacts;         // in the input's units
  // BVH channels of generated poses: two-bone IK on these chains, or on `ik_chains` by name
  // ("A,B,C;D,E,F") when given.
  IkMode ik = IkMode::kLegs;
  std::string ik_chains;
  // A clip of another rig than the model's: "auto" (FindJointMap) or a map file.
  std::string joint_map = "auto";
  // A clip of another rig: its profile (and joint map) when known from more frames than the
  // clip's own given ones (silk eval profiles a take once); null: ProfileOfMotion of the clip's
  // given frames with the map `joint_map` says.
  const RigProfile* input_profile = nullptr;
};

// How the gaps are filled: a model, a pose filler (a test's oracle), or interpolation.
struct FillMethod {
  Inbetweener* model = nullptr;  // with its device; not owned
  PoseFiller filler;             // used when `model` is null; both empty: interpolation
  // The rig of the poses `filler` receives (default: DetectFeatureRig of each clip); a model's
  // is its own.
  std::optional<FeatureRig> filler_rig;
  bool end_correction = true;    // the model's (docs/fill.md, "End correction")
  MirrorMode mirror_average = MirrorMode::kAuto;  // the model's (docs/fill.md, "Mirror average")
  // The model file's blend towards interpolation for short gaps, when it has one (docs/fill.md,
  // "Interpolation blend").
  bool interpolation_blend = true;
};

struct FillReport {
  std::vector<Gap> gaps;  // as filled: validated, sorted by start
  // Through a joint map (a clip of another rig than the model's): DescribeMapping's line; else "".
  std::string mapping;
};

// Fills the gaps of a BVH motion in place. A clip of another skeleton than the model's is
// filled through the joint map (FillMotionThroughMap, lib/fill/through_map.h). Throws a
// one-line silk::Error, leaving `motion` as it was, on anything the clip or the model cannot do.
FillReport FillClip(Motion* motion, const FillRequest& request, const FillMethod& method);
// Fills the gaps of a feature clip's poses in place (the model's skeleton only).
FillReport FillClip(FeatureClip* clip, const FillRequest& request, const FillMethod& method);
// Several BVH motions of the model's skeleton at once: every gap of every clip goes to one call
// of the filler (a model batches them); each clip as FillClip fills it alone, bit for bit.
std::vector<FillReport> FillClips(const std::vector<Motion*>& motions,
                                  const std::vector<FillRequest>& requests,
                                  const FillMethod& method);

// The IK chains a request asks for on `skeleton` (FillRequest::ik, ik_chains).
std::vector<IkChain> IkChainsOf(const Skeleton& skeleton, const FillRequest& request);

// --- The steps -------------------------------------------------------------------------------

// --root FILE: `other`'s trajectory (PosesOf rows of a clip of the same skeleton and rig),
// moved and turned rigidly per gap so that its frame a coincides with the clip's frame a
// (position and facing); rows = the clip's frames, 4 columns, filled inside the gaps (elsewhere
// the clip's own). Throws silk::Error if `other` has no frame b for some gap.
PoseMatrix AlignedRootPath(const PoseMatrix& clip_poses, const PoseMatrix& other_poses,
                           const std::vector<Gap>& gaps);

// Foot lock on one window's generated rows (world frame, after ApplyKnownRows): contacts of
// each foot joint are detected (DetectContacts) over the window's frames, the context, keys and
// keyframe from the input, the generated frames from `generated`. Every run of contact frames
// that holds generated frames is pinned: each of its generated frames gets the foot position of
// the nearest known frame of the run (a, a key, b) when the run holds one, else the run's mean
// position; the `blend` generated frames on either side of a run move by the run's end offset
// scaled down linearly (1 - d / (blend + 1) at d frames away), so the foot eases in and out.
// Joints below a foot (with `parents`) move with it; known frames never change. For BVH output
// the leg IK of the reconstruction then bends the legs to reach the pinned feet.
void LockFeet(const GapWindow& window, const std::vector<int>& feet,
              const std::vector<int>& parents, const ContactThresholds& thresholds,
              PoseMatrix* generated, int blend = 4);

// Fills the gaps of a feature clip's poses in place with `filler` (one call for all gaps).
// With `control`: keys stay bit for bit, the root path is the given one, and the feet are
// locked (LockFeet) when control.feet is not empty.
void FillPoses(PoseMatrix* poses, double fps, const std::vector<Gap>& gaps,
               const PoseFiller& filler, const FillControl& control = {});

// Fills the gaps of a BVH motion in place with `filler` (one call for all gaps): the generated
// poses go back to channels through analytic IK on `ik_chains` (MotionOfPoses), Euler angles
// continuous from frame a, and replace frames a+1..b-1 only.
// With `control` as FillPoses; key frames keep their channel values exactly.
void FillMotion(Motion* motion, const FeatureRig& rig, const std::vector<Gap>& gaps,
                const PoseFiller& filler, const std::vector<IkChain>& ik_chains,
                const FillControl& control = {});

// FillMotion of several motions (each with its rig, gaps, chains and control) with one call of
// `filler` for all their windows.
struct MotionFill {
  Motion* motion = nullptr;
  FeatureRig rig;
  std::vector<Gap> gaps;
  std::vector<IkChain> ik_chains;
  FillControl control;
};
void FillMotions(const std::vector<MotionFill>& fills, const PoseFiller& filler);

}  // namespace silk
