// The layering of silk's library targets (cmake/layers.cmake, docs/building.md "Layers"): no
// file of a layer includes a header of a layer it may not use (one above it or beside it), nor
// of cli/, tests/ or bench/. The table comes from CMake (SILK_LAYER_TABLE, the same entries
// silk_link_layer() links by); the sources are read from SILK_SOURCE_DIR.

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace silk {
namespace {

namespace fs = std::filesystem;

struct Layer {
  std::string folder;             // relative to the repository root: "lib/model"
  std::vector<std::string> uses;  // the layers directly below it
};
using LayerTable = std::map<std::string, Layer>;

std::vector<std::string> Split(const std::string& text, char separator) {
  std::vector<std::string> parts;
  std::string part;
  std::istringstream in(text);
  while (std::getline(in, part, separator)) parts.push_back(part);
  if (!text.empty() && text.back() == separator) parts.push_back("");
  return parts;
}

// "util:lib/util:|dataio:dataio:util|..." (CMake's list with '|' for ';'). An entry naming a
// layer it uses before that layer is defined is refused (the table is ordered bottom-up).
LayerTable ParseLayerTable(const std::string& text) {
  LayerTable table;
  for (const std::string& entry : Split(text, '|')) {
    const std::vector<std::string> fields = Split(entry, ':');
    if (fields.size() < 2 || fields.size() > 3 || fields[0].empty() || fields[1].empty())
      throw std::runtime_error("bad layer table entry '" + entry + "'");
    Layer layer{fields[1], {}};
    if (fields.size() == 3 && !fields[2].empty()) layer.uses = Split(fields[2], ',');
    for (const std::string& use : layer.uses)
      if (!table.count(use))
        throw std::runtime_error("layer '" + fields[0] + "' uses unknown '" + use + "'");
    table[fields[0]] = layer;
  }
  return table;
}

// The layers `name` may include headers of: itself and everything below it.
std::set<std::string> Allowed(const LayerTable& table, const std::string& name) {
  std::set<std::string> allowed{name};
  std::vector<std::string> todo{name};
  while (!todo.empty()) {
    const std::string current = todo.back();
    todo.pop_back();
    for (const std::string& use : table.at(current).uses)
      if (allowed.insert(use).second) todo.push_back(use);
  }
  return allowed;
}

bool StartsWithFolder(const std::string& path, const std::string& folder) {
  return path.size() > folder.size() && path.compare(0, folder.size(), folder) == 0 &&
         path[folder.size()] == '/';
}

// The layer whose folder holds `path` (relative to the root; the longest folder wins), or "".
std::string LayerOf(const LayerTable& table, const std::string& path) {
  std::string best;
  size_t best_length = 0;
  for (const auto& [name, layer] : table) {
    if (StartsWithFolder(path, layer.folder) && layer.folder.size() > best_length) {
      best = name;
      best_length = layer.folder.size();
    }
  }
  return best;
}

// Every `#include "X"` / `#include <X>` line of `content` (line starts only: a commented-out
// include is not one), with its line number.
std::vector<std::pair<int, std::string>> Includes(const std::string& content) {
  std::vector<std::pair<int, std::string>> includes;
  std::istringstream in(content);
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    size_t i = line.find_first_not_of(" \t");
    if (i == std::string::npos || line[i] != '#') continue;
    i = line.find_first_not_of(" \t", i + 1);
    if (i == std::string::npos || line.compare(i, 7, "include") != 0) continue;
    i = line.find_first_of("\"<", i + 7);
    if (i == std::string::npos) continue;
    const size_t end = line.find(line[i] == '"' ? '"' : '>', i + 1);
    if (end == std::string::npos) continue;
    includes.emplace_back(number, line.substr(i + 1, end - i - 1));
  }
  return includes;
}

// What is wrong with the includes of the file at `path` (relative to the root) holding
// `content`: one line per include of a header outside what its layer may use. A file outside
// every layer (cli/, tests/, bench/) may include anything.
std::vector<std::string> LayeringViolations(const LayerTable& table, const std::string& path,
                                            const std::string& content) {
  std::vector<std::string> violations;
  const std::string layer = LayerOf(table, path);
  if (layer.empty()) return violations;
  const std::set<std::string> allowed = Allowed(table, layer);
  for (const auto& [line, header] : Includes(content)) {
    std::string what;
    for (const char* top : {"cli", "tests", "bench"})
      if (StartsWithFolder(header, top)) what = std::string(top) + "/";
    if (what.empty()) {
      const std::string target = LayerOf(table, header);
      if (!target.empty() && !allowed.count(target)) what = "layer " + target;
    }
    if (!what.empty()) {
      violations.push_back(path + ":" + std::to_string(line) + ": layer " + layer + " includes \"" +
                           header + "\" of " + what);
    }
  }
  return violations;
}

LayerTable TheTable() { return ParseLayerTable(SILK_LAYER_TABLE); }

std::string ReadFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

bool IsSource(const fs::path& path) {
  const std::string ext = path.extension().string();
  return ext == ".h" || ext == ".hpp" || ext == ".cpp" || ext == ".cc" || ext == ".in";
}

// ---- The check itself, on synthetic files ----

TEST(Layering, TheTableParsesAndListsWhatEachLayerMayUse) {
  const LayerTable table = TheTable();
  EXPECT_EQ(table.at("model").folder, "lib/model");
  EXPECT_EQ(table.at("dataio").folder, "dataio");
  EXPECT_EQ(Allowed(table, "util"), (std::set<std::string>{"util"}));
  EXPECT_EQ(Allowed(table, "model"),
            (std::set<std::string>{"model", "compute", "windows", "dataio", "util"}));
  EXPECT_EQ(Allowed(table, "eval"), (std::set<std::string>{"eval", "fill", "model", "compute",
                                                           "windows", "dataio", "util"}));
  EXPECT_EQ(Allowed(table, "render"),
            (std::set<std::string>{"render", "windows", "dataio", "util"}));
  EXPECT_THROW(ParseLayerTable("a:lib/a:b|b:lib/b:"), std::runtime_error);  // uses before defined
  EXPECT_THROW(ParseLayerTable("a"), std::runtime_error);
}

TEST(Layering, AnIncludeOfAHigherLayerIsAViolation) {
  const LayerTable table = TheTable();
  const std::vector<std::string> v = LayeringViolations(
      table, "dataio/fake.cpp",
      "#include <vector>\n#include \"lib/util/error.h\"\n#include \"lib/model/model_file.h\"\n");
  ASSERT_EQ(v.size(), 1u);
  EXPECT_EQ(v[0],
            "dataio/fake.cpp:3: layer dataio includes \"lib/model/model_file.h\" of layer "
            "model");
}

TEST(Layering, AnIncludeOfASiblingLayerIsAViolation) {
  const LayerTable table = TheTable();
  // fill and train are both above model; neither may use the other. compute is not below windows.
  EXPECT_EQ(LayeringViolations(table, "lib/fill/x.h", "#include \"lib/train/trainer.h\"\n").size(),
            1u);
  EXPECT_EQ(
      LayeringViolations(table, "lib/windows/x.cpp", "  #  include \"lib/compute/tensor.h\"\n")
          .size(),
      1u);
  EXPECT_EQ(LayeringViolations(table, "lib/compute/x.cpp", "#include \"dataio/bvh.h\"\n").size(),
            1u);
}

TEST(Layering, LibrariesMayNotIncludeCliTestsOrBench) {
  const LayerTable table = TheTable();
  const std::vector<std::string> v =
      LayeringViolations(table, "lib/eval/x.cpp",
                         "#include \"cli/command.h\"\n#include \"tests/test_util.h\"\n"
                         "#include <bench/x.h>\n");
  EXPECT_EQ(v.size(), 3u);
}

TEST(Layering, AllowedIncludesCommentsAndNonLibraryFilesPass) {
  const LayerTable table = TheTable();
  EXPECT_TRUE(LayeringViolations(table, "lib/eval/x.cpp",
                                 "#include \"lib/fill/inbetweener.h\"\n#include \"dataio/bvh.h\"\n"
                                 "#include \"lib/util/error.h\"\n#include \"lib/eval/x.h\"\n")
                  .empty());
  EXPECT_TRUE(LayeringViolations(table, "dataio/x.cpp",
                                 "// #include \"lib/model/model_file.h\"\n"
                                 "const char* s = \"#include \\\"cli/command.h\\\"\";\n")
                  .empty());
  // The subfolder of a layer is that layer; cli/ and tests/ may use everything.
  EXPECT_EQ(LayerOf(table, "lib/compute/tuning/embed.h"), "compute");
  EXPECT_TRUE(LayeringViolations(table, "cli/x.cpp", "#include \"lib/eval/lafan1.h\"\n").empty());
  EXPECT_TRUE(
      LayeringViolations(table, "tests/x.cpp", "#include \"lib/render/svg_plot.h\"\n").empty());
}

// ---- The repository ----

TEST(Layering, EveryFolderOfLibIsALayer) {
  const LayerTable table = TheTable();
  std::set<std::string> folders;
  for (const auto& [name, layer] : table) folders.insert(layer.folder);
  const fs::path root(SILK_SOURCE_DIR);
  for (const fs::directory_entry& entry : fs::directory_iterator(root / "lib")) {
    if (!entry.is_directory()) continue;
    const std::string folder = "lib/" + entry.path().filename().string();
    EXPECT_TRUE(folders.count(folder)) << folder << " is not in cmake/layers.cmake";
  }
  for (const std::string& folder : folders)
    EXPECT_TRUE(fs::is_directory(root / folder)) << folder << " of cmake/layers.cmake is missing";
}

TEST(Layering, NoLibraryFileIncludesAHeaderItsLayerMayNotUse) {
  const LayerTable table = TheTable();
  const fs::path root(SILK_SOURCE_DIR);
  std::map<std::string, int> files_per_layer;
  std::vector<std::string> violations;
  for (const auto& [name, layer] : table) {
    for (const fs::directory_entry& entry : fs::recursive_directory_iterator(root / layer.folder)) {
      if (!entry.is_regular_file() || !IsSource(entry.path())) continue;
      const std::string path = fs::relative(entry.path(), root).generic_string();
      if (LayerOf(table, path) != name) continue;  // a nested layer's file: checked as that one
      ++files_per_layer[name];
      for (const std::string& v : LayeringViolations(table, path, ReadFile(entry.path())))
        violations.push_back(v);
    }
  }
  for (const auto& [name, layer] : table)
    EXPECT_GT(files_per_layer[name], 0) << "no source file found in " << layer.folder;
  std::string all;
  for (const std::string& v : violations) all += v + "\n";
  EXPECT_TRUE(violations.empty()) << violations.size() << " layering violations:\n" << all;
}

}  // namespace
}  // namespace silk
