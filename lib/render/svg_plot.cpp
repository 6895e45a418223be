#include "lib/render/svg_plot.h"

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <sstream>

#include "lib/util/atomic_file.h"
#include "lib/util/error.h"
#include "lib/util/text.h"

namespace silk {

namespace {

std::vector<std::string> SplitCells(const std::string& line) {
  std::vector<std::string> cells;
  size_t begin = 0;
  while (true) {
    size_t end = line.find(',', begin);
    cells.push_back(Trim(line.substr(begin, end == std::string::npos ? end : end - begin)));
    if (end == std::string::npos) break;
    begin = end + 1;
  }
  return cells;
}

}  // namespace

std::string SvgEscape(const std::string& text) {
  std::string out;
  for (char c : text) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&apos;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

std::string SvgNumber(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%.2f", value);
  return text;
}

namespace {

std::string ShellQuoted(const std::string& text) {
  std::string out = "'";
  for (char c : text) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

}  // namespace

void CheckImagePath(const std::string& path) {
  if (path != "-" && !EndsWith(Lower(path), ".png") && !EndsWith(Lower(path), ".svg"))
    throw Error(path + ": unknown image format; name the output .svg or .png");
}

std::string SvgToPng(const std::string& svg) {
  const std::string converter = FindOnPath("rsvg-convert");
  if (converter.empty())
    throw Error(
        "writing PNG needs rsvg-convert on the PATH (Debian package librsvg2-bin: apt-get "
        "install librsvg2-bin); or write an .svg file");
  char svg_path[] = "/tmp/silk-svg-XXXXXX";
  const int fd = mkstemp(svg_path);
  if (fd < 0) throw Error("cannot create a temporary file in /tmp for the SVG");
  const bool written = write(fd, svg.data(), svg.size()) == static_cast<ssize_t>(svg.size());
  close(fd);
  std::string png;
  int status = -1;
  if (written) {
    const std::string command =
        ShellQuoted(converter) + " --format png " + ShellQuoted(svg_path) + " 2>/dev/null";
    if (FILE* pipe = popen(command.c_str(), "r")) {
      char buffer[65536];
      size_t n;
      while ((n = fread(buffer, 1, sizeof buffer, pipe)) > 0) png.append(buffer, n);
      status = pclose(pipe);
    }
  }
  std::remove(svg_path);
  if (!written) throw Error("cannot write the temporary SVG " + std::string(svg_path));
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0 || png.compare(0, 4, "\x89PNG") != 0)
    throw Error(converter + " failed to convert the SVG to PNG");
  return png;
}

void WriteImageFile(const std::string& path, const std::string& svg) {
  CheckImagePath(path);
  WriteFileAtomically(path, EndsWith(Lower(path), ".png") ? SvgToPng(svg) : svg);
}

namespace {

bool Usable(double value, bool log_axis) {
  return std::isfinite(value) && (!log_axis || value > 0);
}

// Maps data values to pixels along one axis.
struct Scale {
  double low = 0, high = 1;  // data range
  double pixel_low = 0, pixel_high = 1;
  bool log = false;
  double operator()(double value) const {
    const double a = log ? std::log10(low) : low;
    const double b = log ? std::log10(high) : high;
    const double v = log ? std::log10(value) : value;
    return pixel_low + (v - a) / (b - a) * (pixel_high - pixel_low);
  }
};

// The data range of `values` widened to a non-empty interval.
void Range(const std::vector<double>& values, bool log_axis, double* low, double* high) {
  *low = std::numeric_limits<double>::infinity();
  *high = -std::numeric_limits<double>::infinity();
  for (double v : values) {
    if (!Usable(v, log_axis)) continue;
    *low = std::min(*low, v);
    *high = std::max(*high, v);
  }
  if (!(*low <= *high)) {
    *low = log_axis ? 0.1 : 0;
    *high = 1;
  }
  if (*low == *high) {
    if (log_axis) {
      *low /= 2;
      *high *= 2;
    } else {
      const double pad = *low == 0 ? 1 : std::abs(*low) * 0.1;
      *low -= pad;
      *high += pad;
    }
  }
}

const char* kFont = "font-family=\"DejaVu Sans, Helvetica, Arial, sans-serif\"";

}  // namespace

int CsvTable::ColumnIndex(const std::string& name) const {
  for (size_t i = 0; i < columns.size(); ++i)
    if (columns[i] == name) return static_cast<int>(i);
  return -1;
}

CsvTable ParseCsvTable(const std::string& text, const std::string& name) {
  CsvTable table;
  std::istringstream in(text);
  std::string line;
  int line_number = 0;
  bool have_header = false;
  while (std::getline(in, line)) {
    ++line_number;
    if (Trim(line).empty()) continue;
    std::vector<std::string> cells = SplitCells(line);
    if (!have_header) {
      table.columns = cells;
      have_header = true;
      continue;
    }
    if (cells.size() != table.columns.size())
      throw Error(name + ":" + std::to_string(line_number) + ": " + std::to_string(cells.size()) +
                  " cells, the header has " + std::to_string(table.columns.size()));
    std::vector<double> row;
    for (size_t i = 0; i < cells.size(); ++i) {
      const char* begin = cells[i].c_str();
      char* end = nullptr;
      errno = 0;
      const double value = std::strtod(begin, &end);
      if (cells[i].empty() || *end != '\0')
        throw Error(name + ":" + std::to_string(line_number) + ": column " + table.columns[i] +
                    ": '" + cells[i] + "' is not a number");
      row.push_back(value);
    }
    table.rows.push_back(std::move(row));
  }
  if (!have_header) throw Error(name + ": empty file (no CSV header)");
  return table;
}

CsvTable ReadCsvTable(const std::string& path) {
  return ParseCsvTable(ReadWholeFile(path), path == "-" ? "<stdin>" : path);
}

namespace {
// m * 10^e with one rounding (0.6, not 0.6000000000000001, for 6 * 10^-1).
double Scaled(double m, int e) { return e >= 0 ? m * std::pow(10.0, e) : m / std::pow(10.0, -e); }
}  // namespace

std::vector<double> LinearTicks(double low, double high, int target) {
  if (!(high > low)) return {low};
  const double raw_step = (high - low) / std::max(1, target);
  const int e = static_cast<int>(std::floor(std::log10(raw_step)));
  // The 1, 2, 5 or 10 x 10^e step whose interval count is nearest the target.
  double multiple = 1;
  for (double m : {2.0, 5.0, 10.0}) {
    if (std::abs((high - low) / Scaled(m, e) - target) <
        std::abs((high - low) / Scaled(multiple, e) - target))
      multiple = m;
  }
  const double step = Scaled(multiple, e);
  std::vector<double> ticks;
  const double tolerance = step * 1e-9;
  for (double k = std::ceil((low - tolerance) / step); k * step <= high + tolerance; k += 1) {
    double v = Scaled(k * multiple, e);
    if (std::abs(v) < tolerance) v = 0;
    ticks.push_back(std::min(std::max(v, low), high));
  }
  return ticks;
}

std::vector<double> LogTicks(double low, double high) {
  std::vector<double> ticks;
  const double decades = std::log10(high / low);
  const std::vector<double> multiples =
      decades < 2 ? std::vector<double>{1, 2, 5} : std::vector<double>{1};
  for (int e = static_cast<int>(std::floor(std::log10(low))) - 1;
       e <= static_cast<int>(std::ceil(std::log10(high))); ++e) {
    for (double m : multiples) {
      const double v = Scaled(m, e);
      if (v >= low * (1 - 1e-12) && v <= high * (1 + 1e-12)) ticks.push_back(v);
    }
  }
  if (ticks.size() < 3) ticks = LinearTicks(low, high, 5);
  return ticks;
}

std::string TickLabel(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%.4g", value);
  return text;
}

std::string ChartSvg(const Chart& chart) {
  const int margin_left = 80, margin_right = 30, margin_top = chart.title.empty() ? 20 : 50;
  const int panel_gap = 70;   // x tick labels and the x label under each panel
  const int legend_row = 28;  // the legend above each panel, clear of the lines
  const int panel_count = static_cast<int>(chart.panels.size());
  const int slot = legend_row + chart.panel_height + panel_gap;
  const int height = margin_top + panel_count * slot;
  const double plot_left = margin_left, plot_right = chart.width - margin_right;

  std::vector<double> all_x;
  for (const Panel& panel : chart.panels)
    for (const Series& s : panel.series) all_x.insert(all_x.end(), s.x.begin(), s.x.end());
  Scale x_scale;
  Range(all_x, false, &x_scale.low, &x_scale.high);
  x_scale.pixel_low = plot_left;
  x_scale.pixel_high = plot_right;
  const std::vector<double> x_ticks = LinearTicks(x_scale.low, x_scale.high, 8);

  std::ostringstream svg;
  svg << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
      << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << chart.width << "\" height=\""
      << height << "\" viewBox=\"0 0 " << chart.width << " " << height << "\">\n"
      << "<rect x=\"0\" y=\"0\" width=\"" << chart.width << "\" height=\"" << height
      << "\" fill=\"white\"/>\n";
  if (!chart.title.empty())
    svg << "<text x=\"" << chart.width / 2 << "\" y=\"30\" text-anchor=\"middle\" " << kFont
        << " font-size=\"18\" font-weight=\"bold\">" << SvgEscape(chart.title) << "</text>\n";

  for (int p = 0; p < panel_count; ++p) {
    const Panel& panel = chart.panels[p];
    const double top = margin_top + p * slot + legend_row;
    const double bottom = top + chart.panel_height;
    std::vector<double> all_y;
    for (const Series& s : panel.series) all_y.insert(all_y.end(), s.y.begin(), s.y.end());
    Scale y_scale;
    y_scale.log = panel.log_y;
    Range(all_y, panel.log_y, &y_scale.low, &y_scale.high);
    // 5% padding (of the drawn span) so that the lines do not run along the frame.
    if (panel.log_y) {
      const double ratio = std::pow(y_scale.high / y_scale.low, 0.05);
      y_scale.low /= ratio;
      y_scale.high *= ratio;
    } else {
      const double span = y_scale.high - y_scale.low;
      y_scale.low -= 0.05 * span;
      y_scale.high += 0.05 * span;
    }
    y_scale.pixel_low = bottom;
    y_scale.pixel_high = top;
    const std::vector<double> y_ticks = panel.log_y ? LogTicks(y_scale.low, y_scale.high)
                                                    : LinearTicks(y_scale.low, y_scale.high, 6);

    svg << "<g class=\"panel\">\n";
    // Grid and ticks.
    for (double t : y_ticks) {
      const std::string y = SvgNumber(y_scale(t));
      svg << "<line x1=\"" << SvgNumber(plot_left) << "\" y1=\"" << y << "\" x2=\""
          << SvgNumber(plot_right) << "\" y2=\"" << y << "\" stroke=\"#e0e0e0\"/>\n"
          << "<line x1=\"" << SvgNumber(plot_left - 5) << "\" y1=\"" << y << "\" x2=\""
          << SvgNumber(plot_left) << "\" y2=\"" << y << "\" stroke=\"black\"/>\n"
          << "<text x=\"" << SvgNumber(plot_left - 8) << "\" y=\"" << y
          << "\" text-anchor=\"end\" dominant-baseline=\"middle\" " << kFont << " font-size=\"12\">"
          << SvgEscape(TickLabel(t)) << "</text>\n";
    }
    for (double t : x_ticks) {
      const std::string x = SvgNumber(x_scale(t));
      svg << "<line x1=\"" << x << "\" y1=\"" << SvgNumber(top) << "\" x2=\"" << x << "\" y2=\""
          << SvgNumber(bottom) << "\" stroke=\"#e0e0e0\"/>\n"
          << "<line x1=\"" << x << "\" y1=\"" << SvgNumber(bottom) << "\" x2=\"" << x << "\" y2=\""
          << SvgNumber(bottom + 5) << "\" stroke=\"black\"/>\n"
          << "<text x=\"" << x << "\" y=\"" << SvgNumber(bottom + 20)
          << "\" text-anchor=\"middle\" " << kFont << " font-size=\"12\">"
          << SvgEscape(TickLabel(t)) << "</text>\n";
    }
    svg << "<rect x=\"" << SvgNumber(plot_left) << "\" y=\"" << SvgNumber(top) << "\" width=\""
        << SvgNumber(plot_right - plot_left) << "\" height=\"" << SvgNumber(bottom - top)
        << "\" fill=\"none\" stroke=\"black\"/>\n";
    // Axis labels.
    svg << "<text x=\"" << SvgNumber((plot_left + plot_right) / 2) << "\" y=\""
        << SvgNumber(bottom + 42) << "\" text-anchor=\"middle\" " << kFont << " font-size=\"14\">"
        << SvgEscape(chart.x_label) << "</text>\n";
    const std::string y_mid = SvgNumber((top + bottom) / 2);
    svg << "<text x=\"20\" y=\"" << y_mid << "\" text-anchor=\"middle\" transform=\"rotate(-90 20 "
        << y_mid << ")\" " << kFont << " font-size=\"14\">"
        << SvgEscape(panel.y_label + (panel.log_y ? " (log scale)" : "")) << "</text>\n";

    // Lines.
    for (const Series& s : panel.series) {
      std::ostringstream points;
      int count = 0;
      for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
        if (!Usable(s.x[i], false) || !Usable(s.y[i], panel.log_y)) continue;
        points << (count++ ? " " : "") << SvgNumber(x_scale(s.x[i])) << ","
               << SvgNumber(y_scale(s.y[i]));
      }
      if (count == 0) continue;
      svg << "<polyline class=\"series\" data-label=\"" << SvgEscape(s.label)
          << "\" fill=\"none\" stroke=\"" << SvgEscape(s.color) << "\" stroke-width=\"2\""
          << (s.dashed ? " stroke-dasharray=\"6,4\"" : "") << " points=\"" << points.str()
          << "\"/>\n";
      if (count == 1) {
        const std::string xy = points.str();
        const size_t comma = xy.find(',');
        svg << "<circle cx=\"" << xy.substr(0, comma) << "\" cy=\"" << xy.substr(comma + 1)
            << "\" r=\"3\" fill=\"" << SvgEscape(s.color) << "\"/>\n";
      }
    }

    // Legend: one row above the panel, left-aligned with it.
    double legend_x = plot_left;
    const double legend_y = top - legend_row / 2.0;
    for (const Series& s : panel.series) {
      bool any = false;
      for (size_t k = 0; k < s.x.size() && k < s.y.size(); ++k)
        any = any || (Usable(s.x[k], false) && Usable(s.y[k], panel.log_y));
      const std::string label = s.label + (any ? "" : " (none)");
      svg << "<line x1=\"" << SvgNumber(legend_x) << "\" y1=\"" << SvgNumber(legend_y) << "\" x2=\""
          << SvgNumber(legend_x + 30) << "\" y2=\"" << SvgNumber(legend_y) << "\" stroke=\""
          << SvgEscape(s.color) << "\" stroke-width=\"2\""
          << (s.dashed ? " stroke-dasharray=\"6,4\"" : "") << "/>\n"
          << "<text x=\"" << SvgNumber(legend_x + 38) << "\" y=\"" << SvgNumber(legend_y)
          << "\" dominant-baseline=\"middle\" " << kFont << " font-size=\"13\">" << SvgEscape(label)
          << "</text>\n";
      legend_x += 38 + 7.5 * label.size() + 30;  // about 7.5 px per character at 13 px
    }
    svg << "</g>\n";
  }
  svg << "</svg>\n";
  return svg.str();
}

Chart TrainingLogChart(const CsvTable& log, const std::string& title, bool log_y,
                       const std::string& name) {
  const int step = log.ColumnIndex("step");
  const int loss = log.ColumnIndex("loss");
  if (step < 0 || loss < 0)
    throw Error(name + ": not a silk train log (needs the columns step and loss)");
  if (log.rows.empty()) throw Error(name + ": no rows (no step logged yet)");
  const int validation = log.ColumnIndex("validation_loss");
  const int position = log.ColumnIndex("validation_position_error");
  // Every row repeats the last validation until the next one: a validation point is drawn at
  // the first row that shows a new (validation_loss, validation_position_error) pair.
  auto column = [&](int index, bool is_validation) {
    Series s;
    for (size_t r = 0; r < log.rows.size(); ++r) {
      const std::vector<double>& row = log.rows[r];
      if (is_validation) {
        if (!(row[index] >= 0)) continue;  // -1: no validation yet
        if (r > 0) {
          bool same = true;
          for (int c : {validation, position})
            if (c >= 0) same = same && row[c] == log.rows[r - 1][c];
          if (same) continue;
        }
      }
      s.x.push_back(row[step]);
      s.y.push_back(row[index]);
    }
    return s;
  };
  Chart chart;
  chart.title = title;
  chart.x_label = "step";
  Panel losses;
  losses.y_label = "L1 loss (normalised features)";
  losses.log_y = log_y;
  Series train = column(loss, false);
  train.label = "training loss";
  train.color = "#1f77b4";
  losses.series.push_back(train);
  if (validation >= 0) {
    Series s = column(validation, true);
    s.label = "validation loss";
    s.color = "#d62728";
    s.dashed = true;
    losses.series.push_back(s);
  }
  chart.panels.push_back(losses);
  if (position >= 0) {
    Panel panel;
    panel.y_label = "position error (cm for LaFAN1)";
    panel.log_y = log_y;
    Series s = column(position, true);
    s.label = "validation position error";
    s.color = "#2ca02c";
    panel.series.push_back(s);
    chart.panels.push_back(panel);
  }
  return chart;
}

}  // namespace silk
