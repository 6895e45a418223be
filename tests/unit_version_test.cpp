// The build info (lib/util/build_info.h, cmake/build_info.cmake) and the version every model
// file records (docs/model-file.md, docs/building.md "Version").

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <string>

#include "lib/model/model_file.h"
#include "lib/util/atomic_file.h"
#include "lib/util/build_info.h"
#include "tests/test_util.h"

namespace silk {
namespace {

namespace fs = std::filesystem;

const std::regex kCommit("[0-9a-f]{12}(-dirty)?|unknown");

// project(silk VERSION x.y.z ...) of the top-level CMakeLists.txt.
std::string ProjectVersion() {
  const std::string text = ReadWholeFile(std::string(SILK_SOURCE_DIR) + "/CMakeLists.txt");
  std::smatch m;
  if (!std::regex_search(text, m, std::regex(R"(project\(silk VERSION ([0-9.]+))"))) return "";
  return m[1];
}

TEST(BuildInfo, VersionIsTheProjectVersionAndTheCommitIsAHashOrUnknown) {
  ASSERT_FALSE(ProjectVersion().empty());
  EXPECT_EQ(std::string(SilkVersion()), ProjectVersion());
  EXPECT_TRUE(std::regex_match(std::string(SilkGitCommit()), kCommit)) << SilkGitCommit();
  EXPECT_EQ(SilkVersionString(),
            ProjectVersion() + " (commit " + std::string(SilkGitCommit()) + ")");
}

ModelFile SmallModel() {
  ModelFile model;
  model.meta.config = test::SmallModelSizes();
  model.meta.skeleton = {{"joints", nlohmann::json::array()}};
  model.meta.feature_layout = {{"pelvis", 0}};
  model.meta.silk_version = "9.9.9";  // ignored: the writer records the running build
  model.meta.silk_commit = "not-this";
  model.tensors[kNormInputMean] = HostTensor({3}, {1.f, 2.f, 3.f});
  model.tensors[kNormInputStd] = HostTensor({3}, {1.f, 1.f, 0.5f});
  model.tensors[kNormOutputMean] = HostTensor({2}, {0.f, -1.f});
  model.tensors[kNormOutputStd] = HostTensor({2}, {2.f, 3.f});
  return model;
}

TEST(BuildInfo, EveryModelFileRecordsTheSilkThatWroteIt) {
  const fs::path dir = test::FreshTestDir("version_model");
  const std::string path = (dir / "model.safetensors").string();
  SaveModelFile(path, SmallModel());
  // In the safetensors metadata, where any reader sees it.
  const TensorFile raw = LoadTensorFile(path, kModelFormat, kModelFormatVersion);
  EXPECT_EQ(raw.metadata.at("silk_version"), SilkVersion());
  EXPECT_EQ(raw.metadata.at("silk_commit"), SilkGitCommit());
  const ModelFile loaded = LoadModelFile(path);
  EXPECT_EQ(loaded.meta.silk_version, SilkVersion());
  EXPECT_EQ(loaded.meta.silk_commit, SilkGitCommit());
}

TEST(BuildInfo, AModelFileWithoutTheVersionStillLoads) {
  const fs::path dir = test::FreshTestDir("version_old_model");
  const std::string path = (dir / "model.safetensors").string();
  SaveModelFile(path, SmallModel());
  // The same file as a silk before the version was recorded wrote it (checksums recomputed).
  TensorFile old = LoadTensorFile(path, kModelFormat, kModelFormatVersion);
  old.metadata.erase("silk_version");
  old.metadata.erase("silk_commit");
  SaveTensorFile(path, old);
  const ModelFile loaded = LoadModelFile(path);
  EXPECT_EQ(loaded.meta.silk_version, "");
  EXPECT_EQ(loaded.meta.silk_commit, "");
  EXPECT_EQ(loaded.meta.config.d_model, 4);
  EXPECT_EQ(loaded.tensors.at(kNormInputStd), HostTensor({3}, {1.f, 1.f, 0.5f}));
}

// cmake/build_info.cmake on a scratch source tree (given the template); returns the commit it
// recorded.
std::string CommitRecordedFor(const fs::path& source) {
  fs::create_directories(source / "lib/util");
  if (!fs::exists(source / "lib/util/git_commit.cpp.in"))
    fs::copy_file(fs::path(SILK_SOURCE_DIR) / "lib/util/git_commit.cpp.in",
                  source / "lib/util/git_commit.cpp.in");
  const fs::path out = source / "out.cpp";
  const std::string command = std::string("'") + SILK_CMAKE_COMMAND + "' -DSOURCE_DIR='" +
                              source.string() + "' -DOUT='" + out.string() + "' -P '" +
                              SILK_SOURCE_DIR + "/cmake/build_info.cmake' >/dev/null 2>&1";
  if (std::system(command.c_str()) != 0) return "(cmake failed)";
  std::smatch m;
  const std::string text = ReadWholeFile(out.string());
  if (!std::regex_search(text, m, std::regex(R"re(SilkGitCommit\(\) \{ return "([^"]*)")re")))
    return "(no commit in the generated file)";
  return m[1];
}

bool Git(const fs::path& repo, const std::string& args) {
  const std::string command = "git -C '" + repo.string() +
                              "' -c user.name=silk -c user.email=silk@localhost "
                              "-c init.defaultBranch=main " +
                              args + " >/dev/null 2>&1";
  return std::system(command.c_str()) == 0;
}

TEST(BuildInfo, OutsideAGitCheckoutTheCommitIsUnknown) {
  // A folder inside another repository (the build folder is in silk's): not its own checkout.
  EXPECT_EQ(CommitRecordedFor(test::FreshTestDir("version_no_git")), "unknown");
}

TEST(BuildInfo, ACheckoutWithEditedTrackedFilesIsDirty) {
  const fs::path repo = test::FreshTestDir("version_git");
  if (!Git(repo, "init -q")) GTEST_SKIP() << "git not available";
  CommitRecordedFor(repo);
  ASSERT_TRUE(Git(repo, "add lib/util/git_commit.cpp.in"));
  ASSERT_TRUE(Git(repo, "commit -q -m first"));
  const std::string clean = CommitRecordedFor(repo);
  EXPECT_TRUE(std::regex_match(clean, std::regex("[0-9a-f]{12}"))) << clean;
  // An untracked file (out.cpp itself) does not make it dirty; an edit of a tracked one does.
  std::ofstream(repo / "lib/util/git_commit.cpp.in", std::ios::app) << "// edited\n";
  EXPECT_EQ(CommitRecordedFor(repo), clean + "-dirty");
}

// A scratch project that links the commit as silk does (cmake/build_info_library.cmake): a
// library `util` whose function returns SilkGitCommit(), and a program `app` that prints it.
void WriteScratchProject(const fs::path& repo) {
  fs::create_directories(repo / "lib/util");
  fs::copy_file(fs::path(SILK_SOURCE_DIR) / "lib/util/git_commit.cpp.in",
                repo / "lib/util/git_commit.cpp.in");
  fs::copy_file(fs::path(SILK_SOURCE_DIR) / "lib/util/build_info.h", repo / "lib/util/build_info.h");
  std::ofstream(repo / "CMakeLists.txt")
      << "cmake_minimum_required(VERSION 3.25)\n"
         "project(scratch LANGUAGES CXX)\n"
         "include(" << SILK_SOURCE_DIR << "/cmake/build_info_library.cmake)\n"
         "add_library(util STATIC util.cpp)\n"
         "target_include_directories(util PUBLIC ${PROJECT_SOURCE_DIR})\n"
         "silk_add_build_info_library(util_build_info util)\n"
         "add_executable(app main.cpp)\n"
         "target_link_libraries(app PRIVATE util)\n";
  std::ofstream(repo / "util.cpp") << "#include \"lib/util/build_info.h\"\n"
                                      "const char* Commit() { return silk::SilkGitCommit(); }\n";
  std::ofstream(repo / "main.cpp") << "#include <cstdio>\n"
                                      "const char* Commit();\n"
                                      "int main() { std::printf(\"%s\", Commit()); }\n";
  std::ofstream(repo / "notes.md") << "notes\n";
}

// COMMAND's own redirections apply inside the parentheses; the rest of its output is dropped.
bool RunQuietly(const std::string& command) {
  return std::system(("(" + command + ") >/dev/null 2>&1").c_str()) == 0;
}

// What `app` prints, or "(failed)".
std::string AppCommit(const fs::path& build) {
  const fs::path out = build / "app.out";
  if (!RunQuietly("'" + (build / "app").string() + "' >'" + out.string() + "'")) return "(failed)";
  return ReadWholeFile(out.string());
}

std::string Head(const fs::path& repo) {
  const fs::path out = repo.parent_path() / "head.txt";
  if (!RunQuietly("git -C '" + repo.string() + "' rev-parse --short=12 HEAD >'" + out.string() +
                  "'"))
    return "(failed)";
  std::string head = ReadWholeFile(out.string());
  while (!head.empty() && head.back() == '\n') head.pop_back();
  return head;
}

// docs/building.md, "Version": a commit alone relinks no program (a test run is not disturbed),
// a program linked for its own reasons takes the commit of that build, and removing it links it
// again with the commit of now.
TEST(BuildInfo, ACommitAloneRelinksNoProgramAndARelinkTakesTheCommitOfNow) {
  const fs::path dir = test::FreshTestDir("version_relink");
  const fs::path repo = dir / "src";
  const fs::path build = dir / "build";
  fs::create_directories(repo);
  if (!Git(repo, "init -q")) GTEST_SKIP() << "git not available";
  WriteScratchProject(repo);
  ASSERT_TRUE(Git(repo, "add -A"));
  ASSERT_TRUE(Git(repo, "commit -q -m first"));
  const std::string cmake = std::string("'") + SILK_CMAKE_COMMAND + "'";
  ASSERT_TRUE(RunQuietly(cmake + " -S '" + repo.string() + "' -B '" + build.string() +
                         "' -G '" + SILK_CMAKE_GENERATOR + "' -DCMAKE_CXX_COMPILER='" +
                         SILK_CXX_COMPILER + "'"));
  const std::string rebuild = cmake + " --build '" + build.string() + "'";
  ASSERT_TRUE(RunQuietly(rebuild));
  const std::string first = Head(repo);
  EXPECT_EQ(AppCommit(build), first);
  const fs::path app = build / "app";
  const auto linked = fs::last_write_time(app);

  // A commit of a file no program is built from: the build info is regenerated, nothing relinked.
  std::ofstream(repo / "notes.md", std::ios::app) << "more\n";
  ASSERT_TRUE(Git(repo, "commit -q -a -m notes"));
  ASSERT_TRUE(RunQuietly(rebuild));
  EXPECT_EQ(fs::last_write_time(app), linked);
  EXPECT_EQ(AppCommit(build), first);
  const std::string second = Head(repo);
  EXPECT_NE(ReadWholeFile((build / "util_build_info_dir/git_commit.cpp").string())
                .find("\"" + second + "\""),
            std::string::npos);

  // An edit of the program's code relinks it, with the commit of that build.
  std::ofstream(repo / "main.cpp", std::ios::app) << "// edited\n";
  ASSERT_TRUE(RunQuietly(rebuild));
  EXPECT_EQ(AppCommit(build), second + "-dirty");

  // Committing that edit changes no code: the program still says what it was linked at, until
  // it is removed and linked again.
  ASSERT_TRUE(Git(repo, "commit -q -a -m edit"));
  ASSERT_TRUE(RunQuietly(rebuild));
  EXPECT_EQ(AppCommit(build), second + "-dirty");
  fs::remove(app);
  ASSERT_TRUE(RunQuietly(rebuild));
  EXPECT_EQ(AppCommit(build), Head(repo));
}

}  // namespace
}  // namespace silk
