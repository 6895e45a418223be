#include "lib/windows/gaps.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <string>

#include "dataio/fk.h"
#include "dataio/reconstruct.h"
#include "dataio/rotation.h"
#include "lib/util/error.h"

namespace silk {

namespace {

bool ParseFrameNumber(const std::string& text, int* value) {
  if (text.empty() || text.size() > 9) return false;
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, *value);
  return ec == std::errc() && ptr == end && *value >= 0;
}

// True if `frame` is one of the frames a gap generates.
bool IsGenerated(const std::vector<Gap>& gaps, int frame) {
  for (const Gap& gap : gaps) {
    if (frame > gap.a && frame < gap.b) return true;
  }
  return false;
}

std::string FrameRange(int first, int last) {
  return first == last ? "frame " + std::to_string(first)
                       : "frames " + std::to_string(first) + ".." + std::to_string(last);
}

}  // namespace

void SetWindowVelocities(GapWindow* window) {
  const int rows = static_cast<int>(window->poses.rows()), joints = window->joints;
  const double fps = window->fps;
  PoseMatrix& v = window->velocities;
  v = PoseMatrix::Zero(rows, window->poses.cols());
  // Context velocities: (t-1, t), or (t, t+1) for the first row when t-1 is not available.
  if (window->before_context.size() > 0)
    VelocityOf(window->before_context.data(), window->poses.row(0).data(), joints, fps,
               v.row(0).data());
  else
    VelocityOf(window->poses.row(0).data(), window->poses.row(1).data(), joints, fps,
               v.row(0).data());
  for (int r = 1; r < kContextFrames; ++r)
    VelocityOf(window->poses.row(r - 1).data(), window->poses.row(r).data(), joints, fps,
               v.row(r).data());
  if (window->after_target.size() > 0)
    VelocityOf(window->poses.row(rows - 1).data(), window->after_target.data(), joints, fps,
               v.row(rows - 1).data());
}

namespace {

// The window of one gap, given a way to get the pose of any original (non-generated) frame.
template <typename PoseOfFrame>
GapWindow MakeWindow(const Gap& gap, int frame_count, int joints, double fps,
                     const std::vector<Gap>& all_gaps, const FillControl& control,
                     PoseOfFrame&& pose_of_frame) {
  const int pose_size = PoseSize(joints);
  GapWindow window;
  window.gap = gap;
  window.joints = joints;
  window.fps = fps;
  const int rows = gap.b - gap.a + kContextFrames;
  const int first = gap.a - (kContextFrames - 1);
  window.poses = PoseMatrix::Zero(rows, pose_size);
  for (int r = 0; r < kContextFrames; ++r) window.poses.row(r) = pose_of_frame(first + r);
  window.poses.row(rows - 1) = pose_of_frame(gap.b);
  const int before = first - 1;
  if (before >= 0 && !IsGenerated(all_gaps, before)) window.before_context = pose_of_frame(before);
  if (gap.b + 1 < frame_count) window.after_target = pose_of_frame(gap.b + 1);
  SetWindowVelocities(&window);
  for (int key : control.keys) {
    if (key <= gap.a || key >= gap.b) continue;
    window.keys.push_back(key);
    window.poses.row(window.row_of_frame(key)) = pose_of_frame(key);
  }
  std::sort(window.keys.begin(), window.keys.end());
  if (control.root) {
    window.root_given = true;
    if (control.root_path.rows() > 0 && control.root_path.rows() < gap.b)
      throw Error("fill: the root path has " + std::to_string(control.root_path.rows()) +
                  " frames, gap " + GapName(gap) + " needs frames up to " +
                  std::to_string(gap.b - 1));
    if (!control.root_facing_defined.empty() &&
        static_cast<int>(control.root_facing_defined.size()) < gap.b)
      throw Error("fill: the root path's facing flags cover " +
                  std::to_string(control.root_facing_defined.size()) + " frames, gap " +
                  GapName(gap) + " needs frames up to " + std::to_string(gap.b - 1));
    window.facing_pinned.assign(rows, 0);
    for (int f = gap.a + 1; f < gap.b; ++f) {
      const int r = window.row_of_frame(f);
      if (window.is_key_row(r)) continue;
      window.facing_pinned[r] =
          control.root_facing_defined.empty() || control.root_facing_defined[f] ? 1 : 0;
      if (control.root_path.rows() > 0) {
        for (int c = 0; c < 4; ++c) window.poses(r, c) = control.root_path(f, c);
      } else {
        const Eigen::RowVectorXd pose = pose_of_frame(f);
        for (int c = 0; c < 4; ++c) window.poses(r, c) = pose[c];
      }
    }
  }
  return window;
}

}  // namespace

Gap ParseGap(const std::string& text) {
  const size_t colon = text.find(':');
  Gap gap;
  if (colon == std::string::npos || !ParseFrameNumber(text.substr(0, colon), &gap.a) ||
      !ParseFrameNumber(text.substr(colon + 1), &gap.b)) {
    throw Error("--gap '" + text +
                "': expected A:B, the frame numbers (from 0) of the keyframes before and after "
                "the gap, e.g. --gap 20:50");
  }
  return gap;
}

std::string GapName(const Gap& gap) { return std::to_string(gap.a) + ":" + std::to_string(gap.b); }

std::vector<Gap> ValidateGaps(std::vector<Gap> gaps, int frame_count, int context_frames) {
  if (gaps.empty()) throw Error("no gap given: pass --gap A:B (frames A+1..B-1 are generated)");
  for (const Gap& gap : gaps) {
    if (gap.b <= gap.a + 1) {
      throw Error("gap " + GapName(gap) + " is empty: B must be at least A+2 (frames A+1..B-1 " +
                  "are generated)");
    }
    if (gap.a < context_frames - 1) {
      throw Error("gap " + GapName(gap) + " needs " + std::to_string(context_frames) +
                  " context frames before frame " + std::to_string(gap.a) + ", the clip has only " +
                  std::to_string(gap.a + 1));
    }
    if (gap.b >= frame_count) {
      throw Error("gap " + GapName(gap) + ": no keyframe after the gap: frame " +
                  std::to_string(gap.b) + " is beyond the clip's last frame " +
                  std::to_string(frame_count - 1));
    }
  }
  std::sort(gaps.begin(), gaps.end(),
            [](const Gap& x, const Gap& y) { return x.a != y.a ? x.a < y.a : x.b < y.b; });
  for (size_t i = 1; i < gaps.size(); ++i) {
    const Gap& earlier = gaps[i - 1];
    const Gap& later = gaps[i];
    if (later.a + 1 <= earlier.b - 1) {
      throw Error("gaps " + GapName(earlier) + " and " + GapName(later) +
                  " overlap: each gap must be a separate run of frames");
    }
    const int first_context = later.a - (context_frames - 1);
    if (first_context < earlier.b) {
      throw Error("gap " + GapName(later) + " needs its context " +
                  FrameRange(first_context, later.a) + " outside gap " + GapName(earlier) +
                  " (which generates " + FrameRange(earlier.a + 1, earlier.b - 1) +
                  "): start it at frame " + std::to_string(earlier.b + context_frames - 1) +
                  " or later");
    }
  }
  return gaps;
}

bool GapWindow::is_key_row(int row) const {
  const int frame = row - anchor_row() + gap.a;
  return row > anchor_row() && row < target_row() &&
         std::binary_search(keys.begin(), keys.end(), frame);
}

std::vector<int> ParseKeyList(const std::string& text) {
  std::vector<int> keys;
  size_t begin = 0;
  while (true) {
    size_t end = text.find(',', begin);
    if (end == std::string::npos) end = text.size();
    const std::string part = text.substr(begin, end - begin);
    int value = -1;
    const auto [ptr, ec] = std::from_chars(part.data(), part.data() + part.size(), value);
    if (part.empty() || ec != std::errc() || ptr != part.data() + part.size() || value < 0)
      throw Error("--key '" + text +
                  "': expected frame numbers (from 0) inside a gap, e.g. --key 115 or "
                  "--key 110,120");
    keys.push_back(value);
    if (end == text.size()) break;
    begin = end + 1;
  }
  return keys;
}

std::vector<int> ValidateKeys(std::vector<int> keys, const std::vector<Gap>& gaps) {
  std::sort(keys.begin(), keys.end());
  for (size_t i = 0; i < keys.size(); ++i) {
    const int key = keys[i];
    if (i > 0 && keys[i - 1] == key)
      throw Error("--key " + std::to_string(key) + " is given twice");
    bool inside = false;
    for (const Gap& gap : gaps) {
      if (key == gap.a || key == gap.b)
        throw Error("--key " + std::to_string(key) + " is a keyframe of gap " + GapName(gap) +
                    " already: a key inside it is one of frames " + std::to_string(gap.a + 1) +
                    ".." + std::to_string(gap.b - 1));
      if (key > gap.a && key < gap.b) inside = true;
    }
    if (!inside) {
      std::string list;
      for (const Gap& gap : gaps)
        list += (list.empty() ? "" : ", ") + std::to_string(gap.a + 1) + ".." +
                std::to_string(gap.b - 1);
      throw Error("--key " + std::to_string(key) +
                  " is not inside a gap: a key must be one of the generated frames (" + list + ")");
    }
  }
  return keys;
}

std::vector<GapWindow> GapWindowsOf(const PoseMatrix& poses, double fps,
                                    const std::vector<Gap>& gaps, const FillControl& control) {
  const int pose_size = static_cast<int>(poses.cols());
  if ((pose_size - 4) % 9 != 0 || pose_size < 13) {
    throw Error("fill: poses have " + std::to_string(pose_size) +
                " values per frame, not 9J + 4 for any number of joints J");
  }
  const int joints = (pose_size - 4) / 9;
  const int frame_count = static_cast<int>(poses.rows());
  std::vector<GapWindow> windows;
  for (const Gap& gap : gaps) {
    windows.push_back(MakeWindow(gap, frame_count, joints, fps, gaps, control,
                                 [&](int f) { return Eigen::RowVectorXd(poses.row(f)); }));
  }
  return windows;
}

std::vector<GapWindow> GapWindowsOf(const Motion& motion, const FeatureRig& rig,
                                    const std::vector<Gap>& gaps, const FillControl& control) {
  const int joints = motion.skeleton.joint_count();
  std::vector<GapWindow> windows;
  for (const Gap& gap : gaps) {
    windows.push_back(
        MakeWindow(gap, motion.frame_count, joints, motion.fps(), gaps, control, [&](int f) {
          Eigen::RowVectorXd pose(PoseSize(joints));
          PoseOfGlobal(GlobalPoseOf(motion, f), rig, pose.data());
          return pose;
        }));
  }
  return windows;
}

PoseMatrix CanonicalWindowPoses(const GapWindow& window) {
  PoseMatrix poses = window.poses;
  CanonicalisePoses(poses.data(), static_cast<int>(poses.rows()), window.joints,
                    window.anchor_row());
  // Missing rows stay zero, but for a key's pose and a given root path's trajectory.
  for (int r = kContextFrames; r < window.target_row(); ++r) {
    if (window.is_key_row(r)) continue;
    if (window.root_given)
      poses.row(r).tail(poses.cols() - 4).setZero();
    else
      poses.row(r).setZero();
  }
  return poses;
}

void WorldOfCanonical(const GapWindow& window, PoseMatrix* poses) {
  WorldOfCanonicalPoses(poses->data(), static_cast<int>(poses->rows()), window.joints,
                        window.poses.row(window.anchor_row()).data());
}

PoseMatrix InterpolatePoses(const double* pose_a, const double* pose_b, int joints, int missing) {
  const int pose_size = PoseSize(joints);
  PoseMatrix out(missing, pose_size);
  const double theta_a = std::atan2(pose_a[3], pose_a[2]);
  const double turn = WrapPi(std::atan2(pose_b[3], pose_b[2]) - theta_a);
  const int rotations = PoseRotationOffset(joints);
  std::vector<Quat> qa(joints);
  std::vector<Quat> qb(joints);
  for (int j = 0; j < joints; ++j) {
    qa[j] = MatrixToQuat(SixDToMatrix(pose_a + rotations + 6 * j));
    qb[j] = MatrixToQuat(SixDToMatrix(pose_b + rotations + 6 * j));
  }
  for (int k = 1; k <= missing; ++k) {
    const double w = static_cast<double>(k) / (missing + 1);
    double* pose = out.row(k - 1).data();
    pose[0] = (1.0 - w) * pose_a[0] + w * pose_b[0];
    pose[1] = (1.0 - w) * pose_a[1] + w * pose_b[1];
    pose[2] = std::cos(theta_a + w * turn);
    pose[3] = std::sin(theta_a + w * turn);
    for (int i = PosePositionOffset(); i < rotations; ++i) {
      pose[i] = (1.0 - w) * pose_a[i] + w * pose_b[i];
    }
    for (int j = 0; j < joints; ++j) {
      const Vec6 six = MatrixTo6D(QuatToMatrix(Slerp(qa[j], qb[j], w)));
      for (int i = 0; i < 6; ++i) pose[rotations + 6 * j + i] = six[i];
    }
  }
  return out;
}

PoseFiller InterpolationFiller() {
  return [](const std::vector<GapWindow>& windows, std::vector<PoseMatrix>* generated) {
    for (size_t i = 0; i < windows.size(); ++i) {
      const GapWindow& window = windows[i];
      // Piecewise between the known rows: a, the keys, b.
      std::vector<int> known{window.anchor_row()};
      for (int key : window.keys) known.push_back(window.row_of_frame(key));
      known.push_back(window.target_row());
      PoseMatrix rows(window.gap.missing(), window.poses.cols());
      for (size_t k = 0; k + 1 < known.size(); ++k) {
        const int from = known[k], to = known[k + 1];
        if (to - from > 1)
          rows.middleRows(from - window.anchor_row(), to - from - 1) =
              InterpolatePoses(window.poses.row(from).data(), window.poses.row(to).data(),
                               window.joints, to - from - 1);
        if (to != window.target_row())
          rows.row(to - window.anchor_row() - 1) = window.poses.row(to);
      }
      (*generated)[i] = std::move(rows);
    }
  };
}

void ApplyKnownRows(const GapWindow& window, PoseMatrix* generated) {
  for (int m = 0; m < generated->rows(); ++m) {
    const int r = kContextFrames + m;
    if (window.is_key_row(r)) {
      generated->row(m) = window.poses.row(r);
    } else if (window.root_given) {
      const bool facing = window.facing_pinned.empty() || window.facing_pinned[r];
      for (int c = 0; c < (facing ? 4 : 2); ++c) (*generated)(m, c) = window.poses(r, c);
    }
  }
}

std::vector<char> FacingDefinedFrames(const PoseMatrix& poses, const FeatureRig& rig) {
  const int joints = static_cast<int>((poses.cols() - 4) / 9);
  std::vector<char> defined(poses.rows());
  for (Eigen::Index f = 0; f < poses.rows(); ++f)
    defined[f] = FacingDefined(poses.row(f).data(), joints, rig) ? 1 : 0;
  return defined;
}

void InterpolateMotionGaps(Motion* motion, const std::vector<Gap>& gaps) {
  const Skeleton& skeleton = motion->skeleton;
  const int joints = skeleton.joint_count();
  for (const Gap& gap : gaps) {
    if (gap.a < 0 || gap.b >= motion->frame_count || gap.b <= gap.a + 1) {
      throw Error("fill: gap " + GapName(gap) + " is not inside the clip of " +
                  std::to_string(motion->frame_count) + " frames");
    }
    const LocalPose start = LocalPoseOf(*motion, gap.a);
    const LocalPose end = LocalPoseOf(*motion, gap.b);
    std::vector<Quat> qa(joints);
    std::vector<Quat> qb(joints);
    for (int j = 0; j < joints; ++j) {
      qa[j] = MatrixToQuat(start.rotation[j]);
      qb[j] = MatrixToQuat(end.rotation[j]);
    }
    LocalPose local = start;
    for (int f = gap.a + 1; f < gap.b; ++f) {
      const double w = static_cast<double>(f - gap.a) / (gap.b - gap.a);
      for (int j = 0; j < joints; ++j) {
        local.rotation[j] = QuatToMatrix(Slerp(qa[j], qb[j], w));
        // Translation = OFFSET with the position channels in place, so this LERPs them.
        local.translation[j] = (1.0 - w) * start.translation[j] + w * end.translation[j];
      }
      ChannelsOfGlobalPose(skeleton, ForwardKinematics(skeleton, local), motion->frame(f - 1),
                           motion->frame(f));
    }
  }
}

}  // namespace silk
