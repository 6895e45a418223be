#pragma once

// Line charts as hand-written SVG (no dependency), for `silk plot`: the loss log of
// `silk train` (MODEL.log.csv) drawn against the step. See docs/training.md.

#include <string>
#include <vector>

namespace silk {

// ---- A numeric CSV table (the training log) ----

struct CsvTable {
  std::vector<std::string> columns;                // the header row
  std::vector<std::vector<double>> rows;           // one per data row, columns.size() values each
  int ColumnIndex(const std::string& name) const;  // -1 if missing
};

// Reads a CSV with a header row and numeric cells ("nan"/"inf" allowed). Blank lines are
// skipped. Throws silk::Error "PATH:LINE: ..." for a row with the wrong cell count or a cell
// that is not a number, and "PATH: ..." for an empty file.
CsvTable ReadCsvTable(const std::string& path);
CsvTable ParseCsvTable(const std::string& text, const std::string& name_for_errors);

// ---- Charts ----

struct Series {
  std::string label;
  std::string color;  // an SVG colour, e.g. "#1f77b4"
  std::vector<double> x, y;
  bool dashed = false;
};

// One panel: its own y axis, all panels share the x axis range.
struct Panel {
  std::string y_label;
  bool log_y = false;
  std::vector<Series> series;
};

struct Chart {
  std::string title;
  std::string x_label;
  std::vector<Panel> panels;  // stacked top to bottom
  int width = 900;
  int panel_height = 320;
};

// "Nice" tick values (1, 2, 5 x 10^k steps) covering [low, high] with about `target` intervals;
// every tick lies in [low, high]. low == high gives that one value.
std::vector<double> LinearTicks(double low, double high, int target);
// Ticks for a log axis over [low, high] (both > 0): powers of ten, with 2 and 5 multiples
// added when the range spans less than two decades (linear ticks when that gives fewer than three).
std::vector<double> LogTicks(double low, double high);
// A tick label: %g with few digits ("0.001", "250", "1e+06").
std::string TickLabel(double value);

// The SVG document. Points that are not finite (and, on a log axis, not > 0) are left out of
// a series' polyline; a series with no points is left out of the panel (its legend entry
// says "(none)").
std::string ChartSvg(const Chart& chart);

// ---- SVG text and image files ----

std::string SvgEscape(const std::string& text);  // &, <, >, " and ' as entities
std::string SvgNumber(double value);             // "%.2f"

// `path` names the image format: ".svg" or ".png" (any case), or "-" (SVG on stdout). Throws
// silk::Error naming the path for any other name.
void CheckImagePath(const std::string& path);
// The PNG of an SVG through rsvg-convert (Debian librsvg2-bin) on the PATH; a one-line
// silk::Error saying what to install when it is missing, or when the conversion fails.
std::string SvgToPng(const std::string& svg);
// Writes the SVG, or its PNG for a .png path, atomically (no partial file on failure).
void WriteImageFile(const std::string& path, const std::string& svg);

// ---- The training log ----

// The chart of a `silk train` log: panel 1 the training loss ("loss", one point per row) and
// the validation loss ("validation_loss"), panel 2 the validation position error
// ("validation_position_error", when present), against "step". The log repeats the last
// validation in every row until the next one, so a validation point is drawn only at the rows
// where the (validation_loss, validation_position_error) pair changes, and not where it is
// negative (no validation yet). Throws silk::Error naming `name_for_errors` when the "step" or
// "loss" column is missing or there are no rows.
Chart TrainingLogChart(const CsvTable& log, const std::string& title, bool log_y,
                       const std::string& name_for_errors);

}  // namespace silk
