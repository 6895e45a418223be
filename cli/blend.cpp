// silk blend: fits a model's blend towards interpolation for short gaps on held-out takes and
// writes the model file with it (docs/fill.md, "Interpolation blend").

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cli/command.h"
#include "cli/options.h"
#include "dataio/bvh.h"
#include "dataio/mirror.h"
#include "lib/fill/inbetweener.h"
#include "lib/fill/interpolation_blend.h"
#include "lib/model/model_file.h"
#include "lib/model/model_io.h"
#include "lib/train/corpus.h"
#include "lib/util/error.h"
#include "lib/util/text.h"
#include "lib/windows/subjects.h"

namespace silk::cli {

namespace {

namespace po = boost::program_options;

// The files of `paths` (SelectBvhFiles: folders' .bvh files, files as given) whose names
// without .bvh are in `takes`.
std::vector<std::string> TakeFiles(const std::vector<std::string>& paths,
                                   const std::vector<std::string>& takes) {
  std::vector<std::string> files;
  for (const std::string& file : SelectBvhFiles(paths, {}))
    if (std::find(takes.begin(), takes.end(), std::filesystem::path(file).stem().string()) !=
        takes.end())
      files.push_back(file);
  for (const std::string& take : takes) {
    const bool found = std::any_of(files.begin(), files.end(), [&](const std::string& f) {
      return std::filesystem::path(f).stem().string() == take;
    });
    if (!found) throw Error("--validation-takes: no " + take + ".bvh in --data");
  }
  return files;
}

int Run(const Args& args) {
  std::string model_path, takes_text = "walk4_subject1,push1_subject2", lengths_text = "1-45";
  std::vector<std::string> data;
  int offset = 20;
  po::options_description options("options");
  options.add_options()("model", po::value(&model_path)->required(), "the model file to fit")(
      "data", po::value(&data)->multitoken()->required(),
      "BVH folders or files holding the validation takes (repeatable)")(
      "validation-takes", po::value(&takes_text)->default_value(takes_text),
      "held-out takes to fit on, file names without .bvh (the training's validation takes: "
      "never the test windows)")(
      "lengths", po::value(&lengths_text)->default_value(lengths_text),
      "gap lengths (missing frames) to fit, e.g. 1-45 or 5,10,15")(
      "offset", po::value(&offset)->default_value(offset), "frames between two windows' starts")(
      "json", "print the fit as JSON instead of a table");
  AddFillMethodOptions(options, false);
  AddOutputOption(options,
                  "model file to write: MODEL's weights with the fitted blend (without it, the "
                  "fit is only printed)");
  AddDeviceOption(options);
  AddGemmOption(options);
  po::positional_options_description positional;
  po::variables_map vm;
  if (!ParseOrHelp(args, "blend",
                   "--model M --data DIR... [--validation-takes A,B] [--lengths 1-45] [-o OUT]",
                   "Fits, per gap length, the weight of a blend of the model's output towards "
                   "interpolation that brings the joints closest to the validation takes (least "
                   "squares), keeps it where it lowers their error, prints the fit and writes "
                   "the model file with it. silk fill and silk eval apply it to gaps without "
                   "keys or a given root path (--interpolation-blend off: the raw model).",
                   options, positional, vm))
    return 0;
  const FillMethod method = FillMethodOptions(vm);
  if (offset < 1) throw Error("--offset must be at least 1");
  // A list of lengths reads as a subject list does ("1-45", "5,10,15").
  std::vector<int> lengths;
  try {
    lengths = ParseSubjectList(lengths_text);
  } catch (const Error& e) {
    throw Error("--lengths: " + std::string(e.what()));
  }
  if (lengths.empty() || lengths.front() < 1) throw Error("--lengths: gap lengths start at 1");
  const std::vector<std::string> takes = SplitCommas(takes_text);
  if (takes.empty()) throw Error("--validation-takes: no take given");
  const std::vector<std::string> files = TakeFiles(data, takes);
  const std::optional<std::string> output = GivenOutput(vm);
  // Before the fit's minutes: a file that cannot be written fails now.
  if (output) {
    const std::filesystem::path folder = std::filesystem::path(*output).parent_path();
    std::error_code error;
    if (!folder.empty() && !std::filesystem::is_directory(folder, error))
      throw Error("-o " + *output + ": no folder " + folder.string());
  }

  Inbetweener model(model_path, DeviceOption(vm));
  model.set_end_correction(method.end_correction);
  std::vector<Motion> motions;
  for (const std::string& file : files) motions.push_back(ReadBvhFile(file));
  model.set_mirror_average(MirrorMapFor(method.mirror_average, motions.front().skeleton,
                                        model.rig(), "--mirror-average"));
  BlendFitOptions fit_options;
  fit_options.lengths = lengths;
  fit_options.offset = offset;
  const bool tty = isatty(STDERR_FILENO) != 0;
  fit_options.progress = [tty](const std::string& line) {
    if (tty) std::cerr << "\r\033[Ksilk blend: " << line << std::flush;
  };
  const std::vector<BlendFitRow> rows = FitInterpolationBlend(model, motions, fit_options);
  if (tty) std::cerr << "\r\033[K";
  const InterpolationBlend blend = BlendOfFit(rows);

  if (vm.count("json")) {
    nlohmann::ordered_json out;
    out["model"] = model_path;
    out["validation_takes"] = takes;
    out["offset"] = offset;
    nlohmann::ordered_json list = nlohmann::ordered_json::array();
    for (const BlendFitRow& r : rows)
      list.push_back({{"missing", r.missing},
                      {"windows", r.windows},
                      {"weight", r.weight},
                      {"model_error", r.model_error},
                      {"interpolation_error", r.interpolation_error},
                      {"blended_error", r.blended_error}});
    out["lengths"] = list;
    std::cout << out.dump(2) << "\n";
  } else {
    std::printf("validation takes %s, windows every %d frames; mean joint error (file units)\n\n",
                takes_text.c_str(), offset);
    std::printf("%7s %8s %7s %10s %14s %10s\n", "missing", "windows", "weight", "model",
                "interpolation", "blended");
    for (const BlendFitRow& r : rows)
      std::printf("%7d %8d %7.3f %10.4f %14.4f %10.4f\n", r.missing, r.windows, r.weight,
                  r.model_error, r.interpolation_error, r.blended_error);
  }
  if (output) {
    ModelFile file = model.model_file();
    NameInitFromByFile(&file.meta.training_options);
    if (blend.empty())
      file.meta.fill_options.erase("interpolation_blend");
    else
      file.meta.fill_options["interpolation_blend"] = blend.ToJson();
    SaveModelFile(*output, file);
    std::cerr << "silk blend: " << (blend.empty() ? "no length gains from a blend; "
                                                   : std::to_string(blend.missing.size()) +
                                                         " gap lengths blended; ")
              << "wrote " << *output << "\n";
  }
  return 0;
}

const Registration kRegistration{"blend",
                                 "fit a model's blend towards interpolation for short gaps",
                                 &Run};

}  // namespace

}  // namespace silk::cli
