// The SVG pictures: silk plot's chart (CSV parsing, ticks, well-formed XML, one polyline point
// per logged row) and silk draw's stick figures (frames, colours, bone geometry).

#include <gtest/gtest.h>

#include <cmath>
#include <iterator>
#include <map>
#include <regex>
#include <string>
#include <vector>

#include "lib/render/pose_strip.h"
#include "lib/render/svg_plot.h"
#include "lib/util/error.h"

namespace silk {
namespace {

const char* kLog =
    "step,loss,validation_loss,validation_position_error,lr,grad_norm,samples_per_second,"
    "elapsed_seconds\n"
    "10,1.200000,-1.000000,-1.0000,1.0e-04,3.1,500.0,1.0\n"
    "20,0.900000,0.950000,12.5000,2.0e-04,2.1,510.0,2.0\n"
    "30,0.700000,0.950000,12.5000,3.0e-04,1.9,505.0,3.0\n"
    "40,0.600000,0.800000,10.0000,2.5e-04,1.5,500.0,4.0\n"
    "50,0.550000,0.800000,10.0000,2.2e-04,1.4,500.0,5.0\n";

struct Element {
  std::string name;
  std::map<std::string, std::string> attributes;
};

// A strict little XML checker for what ChartSvg writes: one prolog, tags nest and close in
// order, attributes are name="value" without raw '<' or '&' other than entities, text has no
// raw '<'. Returns the elements in document order; fails the test on a violation.
std::vector<Element> ParseXml(const std::string& xml) {
  std::vector<Element> elements;
  std::vector<std::string> open;
  size_t i = 0;
  EXPECT_EQ(xml.compare(0, 5, "<?xml"), 0);
  i = xml.find("?>");
  EXPECT_NE(i, std::string::npos);
  i += 2;
  const std::regex entity("^&(amp|lt|gt|quot|apos);");
  auto check_entities = [&](const std::string& text) {
    for (size_t k = 0; k < text.size(); ++k) {
      if (text[k] == '&') {
        EXPECT_TRUE(std::regex_search(text.substr(k, 8), entity)) << text;
      }
      EXPECT_NE(text[k], '<') << text;
    }
  };
  bool root_seen = false;
  while (i < xml.size()) {
    const size_t lt = xml.find('<', i);
    const std::string text = xml.substr(i, lt == std::string::npos ? std::string::npos : lt - i);
    check_entities(text);
    if (open.empty()) {
      EXPECT_EQ(text.find_first_not_of(" \n"), std::string::npos) << "text outside the root";
    }
    if (lt == std::string::npos) break;
    const size_t gt = xml.find('>', lt);
    if (gt == std::string::npos) {
      ADD_FAILURE() << "unterminated tag";
      break;
    }
    std::string tag = xml.substr(lt + 1, gt - lt - 1);
    i = gt + 1;
    if (tag[0] == '/') {
      if (open.empty()) {
        ADD_FAILURE() << "closing " << tag << " with nothing open";
        break;
      }
      EXPECT_EQ(tag.substr(1), open.back());
      open.pop_back();
      continue;
    }
    const bool self_closing = tag.back() == '/';
    if (self_closing) tag.pop_back();
    const std::regex name_re("^([A-Za-z][A-Za-z0-9_-]*)");
    std::smatch m;
    EXPECT_TRUE(std::regex_search(tag, m, name_re)) << tag;
    Element e;
    e.name = m[1];
    std::string rest = m.suffix();
    const std::regex attribute_re("^\\s+([A-Za-z][A-Za-z0-9_:-]*)=\"([^\"]*)\"");
    while (std::regex_search(rest, m, attribute_re)) {
      EXPECT_EQ(e.attributes.count(m[1]), 0u) << "duplicate attribute " << m[1];
      e.attributes[m[1]] = m[2];
      check_entities(m[2]);
      rest = m.suffix();
    }
    EXPECT_EQ(rest.find_first_not_of(" "), std::string::npos) << "junk in tag: " << tag;
    if (open.empty()) {
      EXPECT_FALSE(root_seen) << "two root elements";
      EXPECT_EQ(e.name, "svg");
      root_seen = true;
    }
    if (!self_closing) open.push_back(e.name);
    elements.push_back(e);
  }
  EXPECT_TRUE(open.empty()) << "unclosed " << (open.empty() ? "" : open.back());
  EXPECT_TRUE(root_seen);
  return elements;
}

std::vector<std::pair<double, double>> Points(const std::string& text) {
  std::vector<std::pair<double, double>> points;
  const std::regex point("(-?[0-9.]+),(-?[0-9.]+)");
  for (auto it = std::sregex_iterator(text.begin(), text.end(), point);
       it != std::sregex_iterator(); ++it)
    points.emplace_back(std::stod((*it)[1]), std::stod((*it)[2]));
  return points;
}

TEST(Csv, ParsesHeaderAndNumbersAndSkipsBlankLines) {
  const CsvTable t = ParseCsvTable("a,b\n1,2.5\n\n-3,nan\n", "x.csv");
  ASSERT_EQ(t.columns, (std::vector<std::string>{"a", "b"}));
  ASSERT_EQ(t.rows.size(), 2u);
  EXPECT_EQ(t.rows[0][1], 2.5);
  EXPECT_EQ(t.rows[1][0], -3);
  EXPECT_TRUE(std::isnan(t.rows[1][1]));
  EXPECT_EQ(t.ColumnIndex("b"), 1);
  EXPECT_EQ(t.ColumnIndex("c"), -1);
}

TEST(Csv, BadRowsNameFileAndLine) {
  try {
    ParseCsvTable("a,b\n1,2\n3\n", "x.csv");
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()).rfind("x.csv:3:", 0), 0u) << e.what();
  }
  try {
    ParseCsvTable("a,b\n1,2\n3,4x\n", "x.csv");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("x.csv:3: column b: '4x'"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ParseCsvTable("\n\n", "x.csv"), Error);
}

TEST(Ticks, LinearTicksAreNiceAndInsideTheRange) {
  EXPECT_EQ(LinearTicks(0, 300, 6), (std::vector<double>{0, 50, 100, 150, 200, 250, 300}));
  EXPECT_EQ(LinearTicks(0.13, 0.91, 4), (std::vector<double>{0.2, 0.4, 0.6, 0.8}));
  const std::vector<double> t = LinearTicks(-0.05, 1.05, 6);
  ASSERT_FALSE(t.empty());
  EXPECT_EQ(t.front(), 0);
  EXPECT_DOUBLE_EQ(t.back(), 1.0);
  EXPECT_EQ(LinearTicks(2, 2, 5), (std::vector<double>{2}));
}

TEST(Ticks, LogTicksArePowersOfTenOrTwoAndFiveMultiples) {
  EXPECT_EQ(LogTicks(0.001, 10), (std::vector<double>{0.001, 0.01, 0.1, 1, 10}));
  const std::vector<double> t = LogTicks(0.15, 3);
  ASSERT_EQ(t.size(), 4u);
  EXPECT_DOUBLE_EQ(t[0], 0.2);
  EXPECT_DOUBLE_EQ(t[1], 0.5);
  EXPECT_DOUBLE_EQ(t[2], 1);
  EXPECT_DOUBLE_EQ(t[3], 2);
  EXPECT_EQ(TickLabel(0.001), "0.001");
  EXPECT_EQ(TickLabel(250), "250");
}

TEST(TrainingLogSvg, WellFormedWithOnePointPerRowAndAxesAndLegend) {
  const CsvTable log = ParseCsvTable(kLog, "m.log.csv");
  const std::string svg = ChartSvg(TrainingLogChart(log, "run <1> & co", false, "m.log.csv"));
  const std::vector<Element> elements = ParseXml(svg);
  std::map<std::string, std::string> polylines;
  std::vector<std::string> texts;
  for (const Element& e : elements)
    if (e.name == "polyline") polylines[e.attributes.at("data-label")] = e.attributes.at("points");
  ASSERT_EQ(polylines.size(), 3u);
  // Training loss: every row; validation: the rows with a new validation (steps 20 and 40).
  const auto train = Points(polylines.at("training loss"));
  ASSERT_EQ(train.size(), log.rows.size());
  const auto validation = Points(polylines.at("validation loss"));
  ASSERT_EQ(validation.size(), 2u);
  EXPECT_DOUBLE_EQ(validation[0].first, train[1].first);
  EXPECT_DOUBLE_EQ(validation[1].first, train[3].first);
  EXPECT_EQ(Points(polylines.at("validation position error")).size(), 2u);
  // x increases with the step; a lower loss is drawn higher up the page (larger y).
  for (size_t i = 1; i < train.size(); ++i) {
    EXPECT_GT(train[i].first, train[i - 1].first);
    EXPECT_GT(train[i].second, train[i - 1].second);
  }
  // Every point inside the chart.
  const Element& root = elements.front();
  const double width = std::stod(root.attributes.at("width"));
  const double height = std::stod(root.attributes.at("height"));
  for (const auto& [label, points] : polylines)
    for (const auto& [x, y] : Points(points)) {
      EXPECT_GE(x, 0);
      EXPECT_LE(x, width);
      EXPECT_GE(y, 0);
      EXPECT_LE(y, height);
    }
  // The title is escaped; axis labels, tick labels and legend entries are there.
  EXPECT_NE(svg.find("run &lt;1&gt; &amp; co"), std::string::npos);
  EXPECT_NE(svg.find(">step</text>"), std::string::npos);
  EXPECT_NE(svg.find(">training loss</text>"), std::string::npos);
  EXPECT_NE(svg.find(">validation loss</text>"), std::string::npos);
  EXPECT_NE(svg.find(">50</text>"), std::string::npos);  // the last x tick
  int lines = 0;
  for (const Element& e : elements) lines += e.name == "line";
  EXPECT_GT(lines, 10);  // ticks and grid
}

TEST(TrainingLogSvg, LogScaleLeavesOutNonPositiveValues) {
  const CsvTable log = ParseCsvTable("step,loss\n1,1\n2,0\n3,0.1\n4,0.01\n", "m.log.csv");
  const std::string svg = ChartSvg(TrainingLogChart(log, "", true, "m.log.csv"));
  const std::vector<Element> elements = ParseXml(svg);
  std::vector<std::pair<double, double>> points;
  for (const Element& e : elements)
    if (e.name == "polyline") points = Points(e.attributes.at("points"));
  ASSERT_EQ(points.size(), 3u);
  // Equal ratios are equal distances on a log axis.
  EXPECT_NEAR(points[1].second - points[0].second, points[2].second - points[1].second, 0.02);
  EXPECT_NE(svg.find("(log scale)"), std::string::npos);
}

TEST(TrainingLogSvg, NotATrainingLogIsAnError) {
  EXPECT_THROW(TrainingLogChart(ParseCsvTable("a,b\n1,2\n", "x.csv"), "", false, "x.csv"), Error);
  EXPECT_THROW(TrainingLogChart(ParseCsvTable("step,loss\n", "x.csv"), "", false, "x.csv"), Error);
}

// Appends a joint with Z, Y, X rotation channels (and X, Y, Z position channels for a root).
void AddJoint(Motion* motion, const std::string& name, int parent, Eigen::Vector3d offset,
              bool root = false) {
  Joint joint;
  joint.name = name;
  joint.parent = parent;
  joint.offset = offset;
  if (root)
    for (int axis = 0; axis < 3; ++axis) joint.channels.push_back({false, axis});
  for (int axis : {2, 1, 0}) joint.channels.push_back({true, axis});
  motion->skeleton.joints.push_back(joint);
}

// A 4-joint figure: the root 100 high moving 2 units along +Z per frame, a "leg" of two bones
// of 50 straight down, an "arm" bone of 10 along +Z; no rotations.
Motion StickFigure(int frames) {
  Motion motion;
  AddJoint(&motion, "Hips", -1, {0, 0, 0}, true);
  AddJoint(&motion, "Knee", 0, {0, -50, 0});
  AddJoint(&motion, "Foot", 1, {0, -50, 0});
  AddJoint(&motion, "Arm", 0, {0, 0, 10});
  motion.frame_count = frames;
  motion.values.assign(static_cast<size_t>(frames) * motion.skeleton.channel_count(), 0.0);
  for (int f = 0; f < frames; ++f) {
    motion.frame(f)[1] = 100;
    motion.frame(f)[2] = 2.0 * f;
  }
  return motion;
}

TEST(PoseStrip, FramesAreTheStepsPlusTheGapKeyframes) {
  PoseStripOptions o;
  o.first = 0;
  o.last = 10;
  o.every = 4;
  o.gaps = {{3, 7}};
  EXPECT_EQ(PoseStripFrames(o), (std::vector<int>{0, 3, 4, 7, 8}));
  o.gaps = {{3, 12}};  // a keyframe outside the range is not added
  EXPECT_EQ(PoseStripFrames(o), (std::vector<int>{0, 3, 4, 8}));
  o.every = 0;
  EXPECT_THROW(PoseStripFrames(o), Error);
  o.every = 1;
  o.last = -1;
  EXPECT_THROW(PoseStripFrames(o), Error);
}

TEST(PoseStrip, FiguresHaveTheBonesAtScaleAndTheGapColours) {
  const Motion clip = StickFigure(12);
  PoseStripOptions o;
  o.first = 0;
  o.last = 10;
  o.every = 5;
  o.gaps = {{3, 7}};
  o.figure_height = 150;  // joints span 0..100 high: 1.5 pixels per unit
  o.title = "a <test> & more";
  const std::string svg = PoseStripSvg({{"clip", &clip}, {"again", &clip}}, o);
  const std::vector<Element> elements = ParseXml(svg);
  std::map<int, std::string> colour;          // per frame of the first row
  std::map<int, std::vector<Element>> lines;  // bones per frame of the first row
  int figures = 0, frame = -1;
  for (const Element& e : elements) {
    if (e.name == "g" && e.attributes.count("class") && e.attributes.at("class") == "pose") {
      frame = std::stoi(e.attributes.at("data-frame"));
      if (++figures <= 5) colour[frame] = e.attributes.at("stroke");
    } else if (e.name == "line" && frame >= 0 && figures <= 5 && !e.attributes.count("class")) {
      lines[frame].push_back(e);
    } else if (e.name == "text") {
      frame = -1;  // the frame label closes a figure
    }
  }
  EXPECT_EQ(figures, 10);  // frames 0, 3, 5, 7, 10 in two rows
  EXPECT_EQ(colour,
            (std::map<int, std::string>{
                {0, "#8c8c8c"}, {3, "#d62728"}, {5, "#1f77b4"}, {7, "#d62728"}, {10, "#8c8c8c"}}));
  auto number = [](const Element& e, const char* name) { return std::stod(e.attributes.at(name)); };
  for (const auto& [f, bones] : lines) {
    ASSERT_EQ(bones.size(), 3u) << f;  // one line per joint with a parent
    // Knee and Foot: vertical, 50 units = 75 pixels each; Arm: horizontal, 10 units = 15
    // pixels towards the travel (+Z is drawn to the right), every figure about its own root.
    for (int b : {0, 1}) {
      EXPECT_NEAR(number(bones[b], "x1"), number(bones[b], "x2"), 0.01) << f;
      EXPECT_NEAR(number(bones[b], "y2") - number(bones[b], "y1"), 75.0, 0.01) << f;
    }
    EXPECT_NEAR(number(bones[2], "x2") - number(bones[2], "x1"), 15.0, 0.01) << f;
    EXPECT_NEAR(number(bones[2], "y2"), number(bones[2], "y1"), 0.01) << f;
    // Neighbouring figures are 10 * 1.5 + 12 = 27 pixels apart.
    const int index = static_cast<int>(std::distance(lines.begin(), lines.find(f)));
    EXPECT_NEAR(number(bones[0], "x1") - number(lines.begin()->second[0], "x1"), 27.0 * index, 0.01)
        << f;
  }
  EXPECT_NE(svg.find("a &lt;test&gt; &amp; more"), std::string::npos);
}

// With left and right hips the view follows the facing (+Z here: (left - right) x up), not the
// travel (+X, a side-step): the nose 5 units ahead is drawn 7.5 pixels to the right.
TEST(PoseStrip, ViewIsFromTheSideOfTheFacing) {
  Motion motion;
  AddJoint(&motion, "Hips", -1, {0, 0, 0}, true);
  AddJoint(&motion, "LeftUpLeg", 0, {10, 0, 0});
  AddJoint(&motion, "LeftFoot", 1, {0, -100, 0});
  AddJoint(&motion, "RightUpLeg", 0, {-10, 0, 0});
  AddJoint(&motion, "Nose", 0, {0, 0, 5});
  motion.frame_count = 4;
  motion.values.assign(static_cast<size_t>(4) * motion.skeleton.channel_count(), 0.0);
  for (int f = 0; f < 4; ++f) {
    motion.frame(f)[0] = 3.0 * f;
    motion.frame(f)[1] = 100;
  }
  PoseStripOptions o;
  o.last = 3;
  const std::vector<Element> elements = ParseXml(PoseStripSvg({{"side-step", &motion}}, o));
  int nose_lines = 0;
  bool in_pose = false;
  int bone = 0;
  for (const Element& e : elements) {
    if (e.name == "g") {
      in_pose = true;
      bone = 0;
    } else if (e.name == "text") {
      in_pose = false;
    } else if (e.name == "line" && in_pose && ++bone == 4) {  // Nose, the fourth bone
      EXPECT_NEAR(std::stod(e.attributes.at("x2")) - std::stod(e.attributes.at("x1")), 7.5, 0.01);
      ++nose_lines;
    }
  }
  EXPECT_EQ(nose_lines, 4);
}

TEST(PoseStrip, BadRequestsAreErrors) {
  const Motion clip = StickFigure(12), other = StickFigure(5);
  PoseStripOptions o;
  o.last = 11;
  EXPECT_NO_THROW(PoseStripSvg({{"clip", &clip}}, o));
  EXPECT_THROW(PoseStripSvg({}, o), Error);
  try {
    PoseStripSvg({{"clip", &clip}, {"short", &other}}, o);
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "short has 5 frames; frame 11 is past its end");
  }
  Motion fewer = clip;
  fewer.skeleton.joints.pop_back();
  fewer.values.assign(static_cast<size_t>(12) * fewer.skeleton.channel_count(), 0.0);
  EXPECT_THROW(PoseStripSvg({{"clip", &clip}, {"fewer", &fewer}}, o), Error);
  const Motion long_clip = StickFigure(600);
  o.last = 599;
  EXPECT_THROW(PoseStripSvg({{"long", &long_clip}}, o), Error);  // 600 figures
  o.every = 2;
  EXPECT_NO_THROW(PoseStripSvg({{"long", &long_clip}}, o));
}

}  // namespace
}  // namespace silk
