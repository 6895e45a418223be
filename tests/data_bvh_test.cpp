// Every BVH of the shared data folders loads with the frame count of its folder's FILES.md;
// format -> parse round trips of a LaFAN1 and a Bandai Namco file keep every value and the FK.

#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <string>

#include "dataio/bvh.h"
#include "dataio/fk.h"
#include "lib/util/atomic_file.h"

namespace silk {
namespace {

namespace fs = std::filesystem;

const std::string kData = SILK_SHARED_DATA;

// file name -> frames, from the "| file | frames | bytes |" table of FILES.md.
std::map<std::string, int> FrameTable(const std::string& folder) {
  std::map<std::string, int> table;
  std::ifstream in(folder + "/FILES.md");
  std::string line;
  while (std::getline(in, line)) {
    if (line.size() < 2 || line[0] != '|') continue;
    std::istringstream cells(line.substr(1));
    std::string name;
    std::string frames;
    std::getline(cells, name, '|');
    std::getline(cells, frames, '|');
    auto trim = [](std::string s) {
      const size_t a = s.find_first_not_of(" \t");
      const size_t b = s.find_last_not_of(" \t\r");
      return a == std::string::npos ? std::string() : s.substr(a, b - a + 1);
    };
    name = trim(name);
    frames = trim(frames);
    if (name.size() > 4 && name.substr(name.size() - 4) == ".bvh") {
      table[name] = std::stoi(frames);
    }
  }
  return table;
}

void CheckFolder(const std::string& folder_name, int expected_joints, int expected_channels) {
  const std::string folder = kData + "/" + folder_name;
  ASSERT_TRUE(fs::is_directory(folder)) << folder;
  const std::map<std::string, int> table = FrameTable(folder);
  ASSERT_FALSE(table.empty()) << folder << "/FILES.md";
  int loaded = 0;
  for (const auto& entry : fs::directory_iterator(folder)) {
    if (entry.path().extension() != ".bvh") continue;
    const std::string name = entry.path().filename().string();
    SCOPED_TRACE(name);
    const Motion motion = ReadBvhFile(entry.path().string());
    ASSERT_EQ(table.count(name), 1u) << "not in FILES.md";
    EXPECT_EQ(motion.frame_count, table.at(name));
    EXPECT_EQ(motion.skeleton.joint_count(), expected_joints);
    EXPECT_EQ(motion.skeleton.channel_count(), expected_channels);
    EXPECT_NEAR(motion.frame_time, 1.0 / 30.0, 1e-5);
    ++loaded;
  }
  EXPECT_EQ(loaded, static_cast<int>(table.size()));
  std::cerr << folder_name << ": " << loaded << " files loaded\n";
}

TEST(DataBvh, Lafan1AllLoad) { CheckFolder("lafan1", 22, 69); }
TEST(DataBvh, Lafan1ExcerptsAllLoad) { CheckFolder("lafan1-excerpts", 22, 69); }
TEST(DataBvh, BandaiNamcoAllLoad) { CheckFolder("bandai-namco-1", 22, 132); }

TEST(DataBvh, Lafan1Skeleton) {
  const Motion m = ReadBvhFile(kData + "/lafan1/walk4_subject1.bvh");
  EXPECT_EQ(m.skeleton.joints[0].name, "Hips");
  EXPECT_EQ(m.skeleton.joints[0].channels.size(), 6u);
  EXPECT_EQ(m.skeleton.rotation_order(0), (std::vector<int>{2, 1, 0}));
  int end_sites = 0;
  for (const Joint& joint : m.skeleton.joints) end_sites += joint.end_site.has_value();
  EXPECT_EQ(end_sites, 5);
  // The first values of the first motion line, as in the file.
  EXPECT_DOUBLE_EQ(m.frame(0)[0], -287.536011);
  EXPECT_DOUBLE_EQ(m.frame(0)[3], 92.236234);
}

TEST(DataBvh, BandaiSkeleton) {
  const Motion m = ReadBvhFile(kData + "/bandai-namco-1/dataset-1_bow_active_001.bvh");
  EXPECT_EQ(m.skeleton.joints[0].name, "joint_Root");
  EXPECT_GE(m.skeleton.find("Hips"), 0);
  for (int j = 0; j < m.skeleton.joint_count(); ++j) {
    EXPECT_EQ(m.skeleton.rotation_order(j), (std::vector<int>{2, 0, 1}));
  }
  EXPECT_DOUBLE_EQ(m.frame_time, 0.0333333);
}

void CheckRoundTrip(const std::string& path) {
  SCOPED_TRACE(path);
  const Motion original = ReadBvhFile(path);
  const std::string text = FormatBvh(original);
  const Motion back = ParseBvh(text, "formatted " + path);
  EXPECT_TRUE(back.skeleton == original.skeleton);
  EXPECT_EQ(back.frame_count, original.frame_count);
  EXPECT_DOUBLE_EQ(back.frame_time, original.frame_time);
  ASSERT_EQ(back.values.size(), original.values.size());
  double worst_value = 0.0;
  for (size_t i = 0; i < original.values.size(); ++i) {
    worst_value = std::max(worst_value, std::abs(back.values[i] - original.values[i]));
  }
  EXPECT_LE(worst_value, 1e-6);
  double worst_position = 0.0;
  for (int f = 0; f < original.frame_count; ++f) {
    const GlobalPose a = GlobalPoseOf(original, f);
    const GlobalPose b = GlobalPoseOf(back, f);
    for (int j = 0; j < original.skeleton.joint_count(); ++j) {
      worst_position = std::max(worst_position, (a.position[j] - b.position[j]).norm());
    }
  }
  EXPECT_LE(worst_position, 1e-4);
  std::cerr << fs::path(path).filename().string() << ": round trip max value error " << worst_value
            << ", max FK position error " << worst_position << " cm\n";
  // The formatted text formats to itself.
  EXPECT_EQ(FormatBvh(back), text);
}

TEST(DataBvh, RoundTripLafan1) { CheckRoundTrip(kData + "/lafan1/walk4_subject1.bvh"); }
TEST(DataBvh, RoundTripBandai) {
  CheckRoundTrip(kData + "/bandai-namco-1/dataset-1_dance-short_normal_001.bvh");
}

TEST(DataBvh, ParseTimeOfLargestFile) {
  std::string largest;
  uintmax_t largest_size = 0;
  for (const char* folder : {"lafan1", "lafan1-excerpts", "bandai-namco-1"}) {
    for (const auto& entry : fs::directory_iterator(kData + "/" + folder)) {
      if (entry.path().extension() == ".bvh" && entry.file_size() > largest_size) {
        largest_size = entry.file_size();
        largest = entry.path().string();
      }
    }
  }
  ASSERT_FALSE(largest.empty());
  const std::string text = ReadWholeFile(largest);
  double best_ms = 1e30;
  Motion motion;
  for (int trial = 0; trial < 3; ++trial) {
    const auto start = std::chrono::steady_clock::now();
    motion = ParseBvh(text, largest);
    const auto stop = std::chrono::steady_clock::now();
    best_ms = std::min(best_ms, std::chrono::duration<double, std::milli>(stop - start).count());
  }
  EXPECT_GT(motion.frame_count, 0);
  const auto start = std::chrono::steady_clock::now();
  const std::string formatted = FormatBvh(motion);
  const double format_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  std::cerr << "largest file " << fs::path(largest).filename().string() << " (" << largest_size
            << " bytes, " << motion.frame_count << " frames): parse " << best_ms << " ms, format "
            << format_ms << " ms\n";
}

}  // namespace
}  // namespace silk
