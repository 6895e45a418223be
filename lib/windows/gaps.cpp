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

std::vector<Gap> ValidateGaps(std::vector<Gap> gaps, int frame_count) {
  if (gaps.empty()) throw Error("no gap given: pass --gap A:B (frames A+1..B-1 are generated)");
  for (const Gap& gap : gaps) {
    if (gap.b <= gap.a + 1) {
      throw Error("gap " + GapName(gap) + " is empty: B must be at least A+2 (frames A+1..B-1 " +
                  "are generated)");
    }
    if (gap.a < kContextFrames - 1) {
      throw Error("gap " + GapName(gap) + " needs " + std::to_string(kContextFrames) +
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
    const int first_context = later.a - (kContextFrames - 1);
    if (first_context < earlier.b) {
      throw Error("gap " + GapName(later) + " needs its context " +
                  FrameRange(first_context, later.a) + " outside gap " + GapName(earlier) +
                  " (which generates " + FrameRange(earlier.a + 1, earlier.b - 1) +
                  "): start it at frame " + std::to_string(earlier.b + kContextFrames - 1) +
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

PoseMatrix AlignedRootPath(const PoseMatrix& clip_poses, const PoseMatrix& other_poses,
                           const std::vector<Gap>& gaps) {
  PoseMatrix path = clip_poses.leftCols(4);
  for (const Gap& gap : gaps) {
    if (gap.b >= other_poses.rows())
      throw Error("--root: the path's clip has " + std::to_string(other_poses.rows()) +
                  " frames, gap " + GapName(gap) + " needs frames up to " + std::to_string(gap.b));
    // The rigid move (about world Y) that takes the other clip's frame a onto the clip's.
    const double theta_clip = std::atan2(clip_poses(gap.a, 3), clip_poses(gap.a, 2));
    const double theta_other = std::atan2(other_poses(gap.a, 3), other_poses(gap.a, 2));
    const double turn = theta_clip - theta_other;
    const double c = std::cos(turn), s = std::sin(turn);
    for (int f = gap.a + 1; f < gap.b; ++f) {
      const double dx = other_poses(f, 0) - other_poses(gap.a, 0);
      const double dz = other_poses(f, 1) - other_poses(gap.a, 1);
      // R_y(turn) on the ground plane: (x, z) -> (c x + s z, -s x + c z) (features.h).
      path(f, 0) = clip_poses(gap.a, 0) + c * dx + s * dz;
      path(f, 1) = clip_poses(gap.a, 1) - s * dx + c * dz;
      const double theta = std::atan2(other_poses(f, 3), other_poses(f, 2)) + turn;
      path(f, 2) = std::cos(theta);
      path(f, 3) = std::sin(theta);
    }
  }
  return path;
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
      // World offset -> root space: R_y(θ)^-1 = the transpose of [[c, 0, s], [0, 1, 0], [-s, 0,
      // c]].
      const double c = pose[2], s = pose[3];
      const Vec3 local(c * d.x() - s * d.z(), d.y(), s * d.x() + c * d.z());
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

void FillMotion(Motion* motion, const FeatureRig& rig, const std::vector<Gap>& gaps,
                const PoseFiller& filler, const std::vector<IkChain>& ik_chains,
                const FillControl& control) {
  const std::vector<GapWindow> windows = GapWindowsOf(*motion, rig, gaps, control);
  std::vector<PoseMatrix> generated(windows.size());
  filler(windows, &generated);
  const int channels = motion->skeleton.channel_count();
  const int pose_size = PoseSize(motion->skeleton.joint_count());
  // Check everything before changing the motion, so that a failure leaves it as it was.
  for (size_t i = 0; i < windows.size(); ++i) {
    const Gap& gap = windows[i].gap;
    if (generated[i].rows() != gap.missing() || generated[i].cols() != pose_size) {
      throw Error("fill: the filler returned " + std::to_string(generated[i].rows()) + "x" +
                  std::to_string(generated[i].cols()) + " poses for gap " + GapName(gap) +
                  ", expected " + std::to_string(gap.missing()) + "x" + std::to_string(pose_size));
    }
    if (!generated[i].allFinite()) {
      throw Error("fill: the filler returned a non-finite value for gap " + GapName(gap));
    }
  }
  ApplyControl(windows, control, &generated);
  for (size_t i = 0; i < windows.size(); ++i) {
    const Gap& gap = windows[i].gap;
    ReconstructOptions options;
    options.ik_chains = ik_chains;
    options.seed_channels.assign(motion->frame(gap.a), motion->frame(gap.a) + channels);
    const Motion part = MotionOfPoses(generated[i], motion->skeleton, motion->frame_time, options);
    // Key frames keep their channel values exactly.
    for (int m = 0; m < gap.missing(); ++m)
      if (!windows[i].is_key_row(kContextFrames + m))
        std::copy(part.frame(m), part.frame(m) + channels, motion->frame(gap.a + 1 + m));
  }
}

}  // namespace silk
