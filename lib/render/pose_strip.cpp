#include "lib/render/pose_strip.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <sstream>

#include "dataio/features.h"
#include "dataio/fk.h"
#include "lib/render/svg_plot.h"
#include "lib/util/error.h"

namespace silk {
namespace {

constexpr int kMaxFigures = 500;
constexpr double kLabelWidth = 150;  // pixels left of the figures for the row labels
constexpr double kFigureGap = 12;    // pixels between neighbouring figures
const char* const kKnownColour = "#8c8c8c";
const char* const kGeneratedColour = "#1f77b4";
const char* const kKeyframeColour = "#d62728";

enum class FrameKind { kKnown, kGenerated, kKeyframe };

FrameKind KindOf(int frame, const std::vector<Gap>& gaps, const std::vector<int>& keys) {
  for (int key : keys)
    if (frame == key) return FrameKind::kKeyframe;
  for (const Gap& gap : gaps)
    if (frame == gap.a || frame == gap.b) return FrameKind::kKeyframe;
  for (const Gap& gap : gaps)
    if (frame > gap.a && frame < gap.b) return FrameKind::kGenerated;
  return FrameKind::kKnown;
}

// The character's mean horizontal facing over `frames` (the detected pelvis forward axis), so
// that it is seen from its side; without a detectable rig, the root's horizontal travel from the
// first to the last frame; world X when either is shorter than 1e-6.
Vec3 ViewAxis(const Motion& motion, const std::vector<int>& frames) {
  Vec3 axis = Vec3::Zero();
  try {
    const FeatureRig rig = DetectFeatureRig(motion);
    for (int f : frames)
      axis += GlobalPoseOf(motion, f).rotation[rig.pelvis].col(rig.forward.axis) *
              static_cast<double>(rig.forward.sign);
  } catch (const Error&) {
    axis = GlobalPoseOf(motion, frames.back()).position[0] -
           GlobalPoseOf(motion, frames.front()).position[0];
  }
  axis.y() = 0;
  return axis.norm() < 1e-6 ? Vec3::UnitX() : Vec3(axis.normalized());
}

}  // namespace

std::vector<int> PoseStripFrames(const PoseStripOptions& options) {
  if (options.every < 1) throw Error("--every must be at least 1");
  if (options.first < 0 || options.last < options.first)
    throw Error("the frame range " + std::to_string(options.first) + ":" +
                std::to_string(options.last) + " is empty");
  std::set<int> frames;
  for (int f = options.first; f <= options.last; f += options.every) frames.insert(f);
  for (const Gap& gap : options.gaps)
    for (int f : {gap.a, gap.b})
      if (f >= options.first && f <= options.last) frames.insert(f);
  for (int f : options.keys)
    if (f >= options.first && f <= options.last) frames.insert(f);
  return {frames.begin(), frames.end()};
}

std::string PoseStripSvg(const std::vector<PoseStripRow>& rows, const PoseStripOptions& options) {
  if (rows.empty()) throw Error("nothing to draw");
  const std::vector<int> frames = PoseStripFrames(options);
  if (frames.size() > static_cast<size_t>(kMaxFigures))
    throw Error(std::to_string(frames.size()) + " figures per row is too many (at most " +
                std::to_string(kMaxFigures) + "): draw fewer frames or a larger --every");
  const int joints = rows[0].motion->skeleton.joint_count();
  for (const PoseStripRow& row : rows) {
    if (row.motion->skeleton.joint_count() != joints)
      throw Error(row.label + " has " + std::to_string(row.motion->skeleton.joint_count()) +
                  " joints, " + rows[0].label + " " + std::to_string(joints));
    if (options.last >= row.motion->frame_count)
      throw Error(row.label + " has " + std::to_string(row.motion->frame_count) +
                  " frames; frame " + std::to_string(options.last) + " is past its end");
  }

  // World joint positions of every drawn frame (double FK), and the view's horizontal axis.
  std::vector<std::vector<std::vector<Vec3>>> positions(rows.size());
  for (size_t r = 0; r < rows.size(); ++r)
    for (int f : frames) positions[r].push_back(GlobalPoseOf(*rows[r].motion, f).position);
  const Vec3 across = ViewAxis(*rows[0].motion, frames);

  // u: along `across` from the figure's own root; v: height.
  double u_min = std::numeric_limits<double>::infinity(), u_max = -u_min;
  double v_min = u_min, v_max = -u_min;
  for (const auto& row : positions)
    for (const auto& pose : row)
      for (const Vec3& p : pose) {
        const double u = (p - pose[0]).dot(across);
        u_min = std::min(u_min, u);
        u_max = std::max(u_max, u);
        v_min = std::min(v_min, p.y());
        v_max = std::max(v_max, p.y());
      }
  if (!std::isfinite(u_min + u_max + v_min + v_max))
    throw Error("the clip has joint positions that are not finite numbers");
  const double height = static_cast<double>(options.figure_height);
  const double scale = v_max - v_min > 1e-9 ? height / (v_max - v_min) : 1.0;
  const double figure_width = std::max(20.0, (u_max - u_min) * scale + kFigureGap);
  const double row_height = height + 40;
  const double top = options.title.empty() ? 36 : 60;
  const double width = kLabelWidth + figure_width * frames.size() + 20;
  const double total_height = top + row_height * rows.size() + 10;

  std::ostringstream svg;
  svg << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
      << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << SvgNumber(width) << "\" height=\""
      << SvgNumber(total_height) << "\" viewBox=\"0 0 " << SvgNumber(width) << " "
      << SvgNumber(total_height) << "\" font-family=\"sans-serif\">\n"
      << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  if (!options.title.empty())
    svg << "<text x=\"10\" y=\"24\" font-size=\"16\" font-weight=\"bold\">"
        << SvgEscape(options.title) << "</text>\n";
  // Legend.
  const double legend_y = top - 14;
  double legend_x = 10;
  for (const auto& [colour, text] :
       std::vector<std::pair<const char*, const char*>>{{kKnownColour, "given frames"},
                                                        {kKeyframeColour, "keyframes"},
                                                        {kGeneratedColour, "generated frames"}}) {
    svg << "<line x1=\"" << SvgNumber(legend_x) << "\" y1=\"" << SvgNumber(legend_y - 4)
        << "\" x2=\"" << SvgNumber(legend_x + 18) << "\" y2=\"" << SvgNumber(legend_y - 4)
        << "\" stroke=\"" << colour << "\" stroke-width=\"3\"/>\n"
        << "<text x=\"" << SvgNumber(legend_x + 24) << "\" y=\"" << SvgNumber(legend_y)
        << "\" font-size=\"12\">" << text << "</text>\n";
    legend_x += 150;
  }

  for (size_t r = 0; r < rows.size(); ++r) {
    const double row_top = top + row_height * r;
    auto y_of = [&](double v) { return row_top + 10 + (v_max - v) * scale; };
    svg << "<text x=\"10\" y=\"" << SvgNumber(row_top + 10 + height / 2) << "\" font-size=\"12\">"
        << SvgEscape(rows[r].label) << "</text>\n"
        << "<line class=\"ground\" x1=\"" << SvgNumber(kLabelWidth) << "\" y1=\""
        << SvgNumber(y_of(v_min)) << "\" x2=\"" << SvgNumber(width - 20) << "\" y2=\""
        << SvgNumber(y_of(v_min)) << "\" stroke=\"#d0d0d0\"/>\n";
    for (size_t i = 0; i < frames.size(); ++i) {
      const std::vector<Vec3>& pose = positions[r][i];
      const double x0 = kLabelWidth + figure_width * i + kFigureGap / 2 - u_min * scale;
      auto x_of = [&](const Vec3& p) { return x0 + (p - pose[0]).dot(across) * scale; };
      const FrameKind kind = KindOf(frames[i], options.gaps, options.keys);
      const char* colour = kind == FrameKind::kGenerated  ? kGeneratedColour
                           : kind == FrameKind::kKeyframe ? kKeyframeColour
                                                          : kKnownColour;
      svg << "<g class=\"pose\" data-frame=\"" << frames[i] << "\" stroke=\"" << colour
          << "\" stroke-width=\"" << (kind == FrameKind::kKeyframe ? "2.5" : "1.6")
          << "\" stroke-linecap=\"round\">\n";
      for (int j = 0; j < joints; ++j) {
        const int parent = rows[r].motion->skeleton.joints[j].parent;
        if (parent < 0) continue;
        svg << "<line x1=\"" << SvgNumber(x_of(pose[parent])) << "\" y1=\""
            << SvgNumber(y_of(pose[parent].y())) << "\" x2=\"" << SvgNumber(x_of(pose[j]))
            << "\" y2=\"" << SvgNumber(y_of(pose[j].y())) << "\"/>\n";
      }
      svg << "</g>\n<text x=\"" << SvgNumber(kLabelWidth + figure_width * (i + 0.5)) << "\" y=\""
          << SvgNumber(y_of(v_min) + 14) << "\" font-size=\"9\" text-anchor=\"middle\" fill=\""
          << colour << "\">" << frames[i] << "</text>\n";
    }
  }
  svg << "</svg>\n";
  return svg.str();
}

}  // namespace silk
