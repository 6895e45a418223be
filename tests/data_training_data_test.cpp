#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>

#include "dataio/bvh.h"
#include "lib/model/model_file.h"
#include "lib/model/model_io.h"
#include "lib/train/corpus.h"
#include "lib/util/atomic_file.h"
#include "lib/util/error.h"
#include "tests/test_util.h"

namespace silk {
namespace {

namespace fs = std::filesystem;

const fs::path kData = SILK_SHARED_DATA;

fs::path FreshDir(const std::string& name) { return test::FreshTestDir("data_training_" + name); }

// A folder of links to real takes (the data are read where they are, never copied).
fs::path LinkTakes(const std::string& name, const std::vector<fs::path>& files) {
  fs::path dir = FreshDir(name);
  for (const fs::path& file : files) fs::create_symlink(file, dir / file.filename());
  return dir;
}

using test::ErrorOf;

TEST(TrainingDataReal, WindowsCacheAndBatchesOnTwoLafanTakes) {
  fs::path folder = LinkTakes("two_takes", {kData / "lafan1/push1_subject2.bvh",
                                            kData / "lafan1/fallAndGetUp3_subject1.bvh",
                                            kData / "lafan1/ground1_subject5.bvh"});
  fs::path cache = FreshDir("two_takes_cache");
  // Subject 5 is filtered out.
  std::vector<std::string> files = SelectBvhFiles({folder.string()}, ParseSubjectList("1-4"));
  ASSERT_EQ(files.size(), 2u);
  DataOptions options;
  CorpusLoadStats first_stats, second_stats;
  TrainingCorpus first = LoadTrainingCorpus(files, cache.string(), options, &first_stats);
  TrainingCorpus second = LoadTrainingCorpus(files, cache.string(), options, &second_stats);
  std::fprintf(stderr, "features of 2 takes: %.3f s parsing BVH, %.3f s from the cache\n",
               first_stats.seconds, second_stats.seconds);
  EXPECT_EQ(first_stats.parsed, 2);
  EXPECT_EQ(first_stats.from_cache, 0);
  EXPECT_EQ(second_stats.parsed, 0);
  EXPECT_EQ(second_stats.from_cache, 2);
  int cache_files = 0;
  for (const auto& entry : fs::directory_iterator(cache)) {
    EXPECT_EQ(entry.path().extension(), ".silkfeat");
    ++cache_files;
  }
  EXPECT_EQ(cache_files, 2);

  ASSERT_EQ(first.takes.size(), 2u);
  EXPECT_EQ(first.skeleton.joint_count(), 22);
  EXPECT_EQ(first.skeleton.joints[first.rig.pelvis].name, "Hips");
  for (int t = 0; t < 2; ++t) {
    EXPECT_EQ(first.takes[t].poses.rows(), 3066);  // lafan1/FILES.md
    EXPECT_EQ(first.takes[t].poses.cols(), PoseSize(22));
    EXPECT_TRUE(first.takes[t].poses == second.takes[t].poses) << "cache round trip, take " << t;
    EXPECT_NEAR(first.takes[t].fps, 30.0, 1e-3);  // Frame Time: 0.033333
  }
  EXPECT_EQ(first.takes[0].name, "fallAndGetUp3_subject1");
  EXPECT_EQ(first.takes[1].subject, 2);

  for (int t = 0; t < 2; ++t) {
    std::vector<WindowRef> windows = MakeWindows(first, {t}, 5);
    const int n = static_cast<int>(first.takes[t].poses.rows());
    EXPECT_EQ(static_cast<int>(windows.size()), (n - 42) / 5 + 1);  // 605
    EXPECT_EQ(windows.back().start + kWindowLength, 3062);
    EXPECT_EQ(MakeWindows(first, {t}, 20).size(), static_cast<size_t>((n - 42) / 20 + 1));
  }

  // Normalisation over real windows, then a batch: sizes and zero-filled missing frames.
  std::vector<WindowRef> windows = MakeWindows(first, {0, 1}, 20);
  Normalisation norm = ComputeNormalisation(first, windows, options);
  ASSERT_EQ(norm.input_mean.size(), 404u);
  ASSERT_EQ(norm.output_mean.size(), 202u);
  for (double s : norm.input_std) EXPECT_GE(s, kMinStd);
  Batch batch = MakeBatch(first, {windows[10], windows[200]}, 30, norm, options);
  EXPECT_EQ(batch.frames, 41);
  EXPECT_EQ(batch.d_in, 404);
  for (int t = 10; t < 40; ++t) {
    for (int i = 0; i < 404; ++i) ASSERT_EQ(batch.inputs[(41 + t) * 404 + i], 0.0f);
  }
  // Normalised features of real data are of order 1.
  double sum_abs = 0;
  for (float v : batch.outputs) sum_abs += std::abs(v);
  EXPECT_LT(sum_abs / batch.outputs.size(), 3.0);
  EXPECT_GT(sum_abs / batch.outputs.size(), 0.05);

  // The model-file JSON of this data.
  nlohmann::json skeleton = SkeletonJson(first.skeleton);
  ASSERT_EQ(skeleton["joints"].size(), 22u);
  EXPECT_EQ(skeleton["joints"][3]["name"], "LeftFoot");
  EXPECT_EQ(skeleton["joints"][3]["parent"], 2);
  nlohmann::json layout = FeatureLayoutJson(first.skeleton, first.rig, options);
  EXPECT_EQ(layout["d_in"], 404);
  EXPECT_EQ(layout["pelvis_name"], "Hips");
}

TEST(TrainingDataReal, MixedSkeletonFolderIsRetargetedOntoTheFirstFile) {
  fs::path folder = LinkTakes("mixed", {kData / "lafan1/push1_subject2.bvh"});
  fs::path bandai = folder / "dataset-1_bow_active_001.bvh";
  fs::copy_file(kData / "bandai-namco-1/dataset-1_bow_active_001.bvh", bandai);
  std::vector<std::string> files = SelectBvhFiles({folder.string()}, {});
  ASSERT_EQ(files.size(), 2u);
  // Files load in path order: the Bandai file comes first and is the skeleton trained; the
  // LaFAN1 take is retargeted onto it, frame for frame (both are at 30 fps).
  const TrainingCorpus corpus = LoadTrainingCorpus(files, "", DataOptions());
  ASSERT_EQ(corpus.takes.size(), 2u);
  EXPECT_EQ(corpus.skeleton.joints[0].name, "joint_Root");
  const Motion lafan = ReadBvhFile((folder / "push1_subject2.bvh").string());
  EXPECT_EQ(corpus.takes[1].poses.rows(), lafan.frame_count);
  EXPECT_EQ(corpus.takes[1].poses.cols(), PoseSize(corpus.skeleton.joint_count()));
  EXPECT_EQ(corpus.takes[1].rig.pelvis, corpus.rig.pelvis);
}

// A fine-tune's data of another rig is retargeted onto the model's skeleton at the model's
// 30 fps, while LaFAN1's files print their frame time as 0.033333 s (29.9997 fps): the same rate
// by the one rule (dataio/retarget.h kSameRateTolerance), so the two load together.
TEST(TrainingDataReal, TakesRetargetedOntoAModelAtItsRateLoadBesideLaFan1Files) {
  fs::path folder = LinkTakes("onto_model", {kData / "lafan1/push1_subject2.bvh"});
  const std::string bandai = (folder / "zz_dataset-1_bow_active_001.bvh").string();
  fs::copy_file(kData / "bandai-namco-1/dataset-1_bow_active_001.bvh", bandai);
  const std::string model = std::string(SILK_SOURCE_DIR) + "/models/silk-small-lafan1.safetensors";
  const ModelFile file = LoadModelFile(model);
  TrainingSkeleton onto;
  onto.skeleton = ModelSkeletonOf(file, model);
  onto.rig = ModelFeatureRigOf(file, model);
  onto.fps = ModelFramesPerSecond(file);
  onto.profile = ModelRigProfile(file, model);
  const std::vector<std::string> files = {(folder / "push1_subject2.bvh").string(), bandai};
  const TrainingCorpus corpus = LoadTrainingCorpus(files, "", DataOptions(), nullptr, &onto);
  ASSERT_EQ(corpus.takes.size(), 2u);
  EXPECT_EQ(corpus.skeleton.joints[0].name, "Hips");
  EXPECT_EQ(corpus.takes[1].poses.cols(), PoseSize(corpus.skeleton.joint_count()));
}

TEST(TrainingDataReal, CorruptFileAmongGoodOnesIsNamed) {
  fs::path folder = LinkTakes("corrupt", {kData / "lafan1/push1_subject2.bvh"});
  std::string text = ReadWholeFile((kData / "lafan1/push1_subject2.bvh").string());
  fs::path broken = folder / "push9_subject2.bvh";
  std::ofstream(broken, std::ios::binary) << text.substr(0, text.size() / 2 + 13);
  std::vector<std::string> files = SelectBvhFiles({folder.string()}, ParseSubjectList("2"));
  ASSERT_EQ(files.size(), 2u);
  std::string message = ErrorOf([&] { LoadTrainingCorpus(files, "", DataOptions()); });
  EXPECT_EQ(message.rfind(broken.string(), 0), 0u) << message;
}

TEST(TrainingDataReal, FailedLoadLeavesNoEmptyCacheFolderButKeepsGoodEntries) {
  fs::path folder = FreshDir("failed_load");
  const std::string text = ReadWholeFile((kData / "lafan1/push1_subject2.bvh").string());
  fs::path good = folder / "a_push1_subject2.bvh";
  fs::path broken = folder / "b_push9_subject2.bvh";
  std::ofstream(good, std::ios::binary) << text;
  std::ofstream(broken, std::ios::binary) << text.substr(0, text.size() / 2 + 13);

  // The only file is bad: the folder this load created is gone again.
  fs::path cache = folder / "m.safetensors.cache";
  std::string message = ErrorOf([&] { LoadTrainingCorpus({broken.string()}, cache.string(), {}); });
  EXPECT_EQ(message.rfind(broken.string(), 0), 0u) << message;
  EXPECT_FALSE(fs::exists(cache));

  // A good file before the bad one: its entry is valid and stays for the next run.
  message = ErrorOf([&] {
    LoadTrainingCorpus({good.string(), broken.string()}, cache.string(), {});
  });
  EXPECT_EQ(message.rfind(broken.string(), 0), 0u) << message;
  ASSERT_TRUE(fs::is_directory(cache));
  EXPECT_EQ(std::distance(fs::directory_iterator(cache), fs::directory_iterator()), 1);

  // A folder that was there before is never removed, even when empty.
  fs::path existing = folder / "existing.cache";
  fs::create_directories(existing);
  ErrorOf([&] { LoadTrainingCorpus({broken.string()}, existing.string(), {}); });
  EXPECT_TRUE(fs::is_directory(existing));
}

TEST(TrainingDataReal, CacheKeyFollowsContentAndDamagedEntriesAreRebuilt) {
  fs::path folder = FreshDir("cache_key");
  fs::path cache = folder / "cache";
  fs::path bvh = folder / "dataset-1_bow_active_001.bvh";
  fs::copy_file(kData / "bandai-namco-1/dataset-1_bow_active_001.bvh", bvh);
  CorpusLoadStats stats;
  TrainingCorpus original = LoadTrainingCorpus({bvh.string()}, cache.string(), {}, &stats);
  EXPECT_EQ(stats.parsed, 1);
  auto entries = [&] {
    std::vector<fs::path> paths;
    for (const auto& entry : fs::directory_iterator(cache)) paths.push_back(entry.path());
    return paths;
  };
  ASSERT_EQ(entries().size(), 1u);
  // A damaged entry is rebuilt from the BVH.
  fs::path entry = entries()[0];
  std::string bytes = ReadWholeFile(entry.string());
  std::ofstream(entry, std::ios::binary | std::ios::trunc) << bytes.substr(0, bytes.size() / 2);
  TrainingCorpus rebuilt = LoadTrainingCorpus({bvh.string()}, cache.string(), {}, &stats);
  EXPECT_EQ(stats.parsed, 1);
  EXPECT_EQ(stats.from_cache, 0);
  EXPECT_TRUE(rebuilt.takes[0].poses == original.takes[0].poses);
  EXPECT_EQ(ReadWholeFile(entry.string()), bytes);
  // Other bytes, other key: a second entry, parsed again.
  std::ofstream(bvh, std::ios::binary | std::ios::app) << "\n";
  LoadTrainingCorpus({bvh.string()}, cache.string(), {}, &stats);
  EXPECT_EQ(stats.parsed, 1);
  EXPECT_EQ(entries().size(), 2u);
  LoadTrainingCorpus({bvh.string()}, cache.string(), {}, &stats);
  EXPECT_EQ(stats.from_cache, 1);
}

}  // namespace
}  // namespace silk
