// silk plot: the loss log of silk train (MODEL.log.csv) as an SVG or PNG chart.

#include <filesystem>
#include <string>

#include "cli/command.h"
#include "cli/options.h"
#include "lib/render/svg_plot.h"
#include "lib/util/error.h"

namespace silk::cli {
namespace {

int Run(const Args& args) {
  namespace po = boost::program_options;
  std::string log_path = "-", title;
  bool log_y = false;
  int width = 900;
  po::options_description opts("options");
  opts.add_options()("log", po::value(&log_path)->default_value(log_path),
                     "the CSV log of silk train (MODEL.log.csv; - = stdin)")(
      "title", po::value(&title), "chart title (default: the log file name)")(
      "log-y", po::bool_switch(&log_y), "logarithmic y axes")(
      "width", po::value(&width)->default_value(width), "chart width in pixels");
  AddOutputOption(opts,
                  "chart file: .svg, or .png (needs rsvg-convert); - (the default) = SVG on "
                  "stdout");
  po::positional_options_description positional;
  positional.add("log", 1);
  po::variables_map vm;
  if (!ParseOrHelp(args, "plot", "LOG.csv [-o curve.svg|curve.png] [--title T] [--log-y]",
                   "Draws the training loss and the validation loss against the step (top "
                   "panel) and the validation position error of the missing frames (bottom "
                   "panel) from the log that silk train writes next to the model.",
                   opts, positional, vm))
    return 0;
  const std::string out = OutputOption(vm, "-");
  if (width < 300 || width > 10000) throw Error("--width must be between 300 and 10000");
  CheckImagePath(out);
  if (!vm.count("title"))
    title = log_path == "-" ? "silk train" : std::filesystem::path(log_path).filename().string();
  const std::string name = log_path == "-" ? "<stdin>" : log_path;
  Chart chart = TrainingLogChart(ReadCsvTable(log_path), title, log_y, name);
  chart.width = width;
  WriteImageFile(out, ChartSvg(chart));
  return 0;
}

const Registration kRegistration{"plot", "draw the loss curves of a silk train log (SVG/PNG)",
                                 &Run};

}  // namespace
}  // namespace silk::cli
