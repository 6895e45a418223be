// silk draw: stick figures of a BVH clip's frames side by side (SVG or PNG), the generated
// frames of the gaps in colour; several clips (e.g. the fill, the interpolation and the
// original) in rows one above the other, at the same frames.

#include <algorithm>
#include <filesystem>
#include <string>
#include <vector>

#include "cli/command.h"
#include "cli/options.h"
#include "dataio/bvh.h"
#include "lib/render/pose_strip.h"
#include "lib/render/svg_plot.h"
#include "lib/util/error.h"

namespace silk::cli {
namespace {

// "A:B" with A <= B, two non-negative integers.
void ParseFrameRange(const std::string& text, int* first, int* last) {
  const Gap range = [&] {
    try {
      return ParseGap(text);
    } catch (const Error&) {
      throw Error("--frames must be FIRST:LAST (two frame numbers), not '" + text + "'");
    }
  }();
  if (range.b < range.a) throw Error("--frames " + text + ": LAST is before FIRST");
  *first = range.a;
  *last = range.b;
}

int Run(const Args& args) {
  namespace po = boost::program_options;
  std::vector<std::string> inputs, gap_texts, key_texts;
  std::string frames_text, title;
  int every = 0, height = 150;
  po::options_description opts("options");
  opts.add_options()("in", po::value(&inputs)->multitoken(),
                     "BVH file(s), one row each, same skeleton (- = stdin, once)")(
      "gap", po::value(&gap_texts)->multitoken(),
      "A:B: frames A+1..B-1 were generated (drawn blue, A and B red); repeatable")(
      "key", po::value(&key_texts)->multitoken(),
      "K[,K2...]: keys inside the gaps (silk fill --key), drawn red like A and B")(
      "frames", po::value(&frames_text),
      "FIRST:LAST frames to draw (default: 10 before the first gap to 10 after the last, "
      "else the whole clip)")("every", po::value(&every),
                              "draw every N-th frame (default: about 40 figures per row)")(
      "height", po::value(&height)->default_value(height), "figure height in pixels")(
      "title", po::value(&title), "picture title (default: the first file name)");
  AddOutputOption(opts,
                  "picture file: .svg, or .png (needs rsvg-convert); - (the default) = SVG on "
                  "stdout");
  po::positional_options_description positional;
  positional.add("in", -1);
  po::variables_map vm;
  if (!ParseOrHelp(args, "draw", "IN.bvh [MORE.bvh ...] [--gap A:B ...] [-o picture.svg|.png]",
                   "Draws stick figures of the clip's frames side by side, seen from the side "
                   "of the root's travel, Y up. With --gap the generated frames are blue and "
                   "the keyframes red; more files (e.g. silk fill's result, the --interp one "
                   "and the original) are drawn in rows at the same frames.",
                   opts, positional, vm))
    return 0;
  const std::string out = OutputOption(vm, "-");
  if (inputs.empty()) inputs.push_back("-");
  if (std::count(inputs.begin(), inputs.end(), "-") > 1)
    throw Error("stdin (-) can be read only once");
  if (height < 40 || height > 2000) throw Error("--height must be between 40 and 2000");
  CheckImagePath(out);

  std::vector<Motion> motions;
  for (const std::string& path : inputs) motions.push_back(ReadBvhFile(path));
  std::vector<PoseStripRow> rows;
  for (size_t i = 0; i < inputs.size(); ++i)
    rows.push_back(
        {inputs[i] == "-" ? "<stdin>" : std::filesystem::path(inputs[i]).filename().string(),
         &motions[i]});

  PoseStripOptions options;
  for (const std::string& text : gap_texts) options.gaps.push_back(ParseGap(text));
  const int frame_count = motions[0].frame_count;
  if (frame_count < 1) throw Error(rows[0].label + " has no frames");
  if (!frames_text.empty()) {
    ParseFrameRange(frames_text, &options.first, &options.last);
  } else if (!options.gaps.empty()) {
    int a = options.gaps[0].a, b = options.gaps[0].b;
    for (const Gap& gap : options.gaps) {
      a = std::min(a, gap.a);
      b = std::max(b, gap.b);
    }
    options.first = std::max(0, a - 10);
    options.last = std::min(frame_count - 1, b + 10);
  } else {
    options.first = 0;
    options.last = frame_count - 1;
  }
  for (const Gap& gap : options.gaps)
    if (gap.b >= frame_count || gap.b <= gap.a)
      throw Error("--gap " + GapName(gap) + " is not a gap of " + rows[0].label + " (" +
                  std::to_string(frame_count) + " frames)");
  {
    std::vector<int> keys;
    for (const std::string& text : key_texts)
      for (int key : ParseKeyList(text)) keys.push_back(key);
    if (!keys.empty()) {
      if (options.gaps.empty()) throw Error("--key needs the --gap it lies in");
      options.keys = ValidateKeys(keys, options.gaps);
    }
  }
  const int span = options.last - options.first + 1;
  options.every = vm.count("every") ? every : std::max(1, (span + 39) / 40);
  options.figure_height = height;
  options.title = vm.count("title") ? title : rows[0].label;
  WriteImageFile(out, PoseStripSvg(rows, options));
  return 0;
}

const Registration kRegistration{"draw", "draw stick figures of BVH frames (SVG/PNG)", &Run};

}  // namespace
}  // namespace silk::cli
