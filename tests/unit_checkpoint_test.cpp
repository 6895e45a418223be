// Checkpoints (lib/train/checkpoint.h): the resume file holds only the optimiser state and names
// the checksum of the model file's tensors; a checkpoint killed at any point still loads.

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "lib/model/model_file.h"
#include "lib/train/checkpoint.h"
#include "lib/util/atomic_file.h"
#include "lib/util/error.h"
#include "tests/test_util.h"

namespace silk {
namespace {

namespace fs = std::filesystem;

// A small model file whose tensors depend on `step`.
ModelFile Model(int step) {
  ModelFile file;
  file.meta.config = test::SmallModelSizes();
  file.meta.training_step = step;
  file.tensors["inp.weight"] = HostTensor({4, 3}, std::vector<float>(12, 0.5f + step));
  for (const char* name : {kNormInputMean, kNormInputStd})
    file.tensors[name] = HostTensor({3}, std::vector<float>(3, 1.0f));
  for (const char* name : {kNormOutputMean, kNormOutputStd})
    file.tensors[name] = HostTensor({2}, std::vector<float>(2, 1.0f));
  return file;
}

ResumeFile Resume(int step) {
  ResumeFile resume;
  resume.step = step;
  resume.state = {{"rng", "1 2 3"}, {"sampler_epoch", step}};
  resume.tensors["adam.m"] = HostTensor({12}, std::vector<float>(12, 0.25f * step));
  resume.tensors["adam.v"] = HostTensor({12}, std::vector<float>(12, 0.125f * step));
  return resume;
}

std::string Fresh(const std::string& name) {
  return (test::FreshTestDir("checkpoint_" + name) / "m.safetensors").string();
}

TEST(Checkpoint, ResumeFileHoldsOnlyTheOptimiserStateAndNamesTheModel) {
  const std::string path = Fresh("roundtrip");
  SaveCheckpoint(path, Model(10), Resume(10));
  EXPECT_FALSE(fs::exists(NextModelPathOf(path)));
  const ResumeFile raw = LoadResumeFile(ResumePathOf(path));
  EXPECT_EQ(raw.tensors.size(), 2u);  // adam.m, adam.v
  EXPECT_EQ(raw.state.at("model_checksum").get<std::string>().size(), 16u);
  // The resume file is a fraction of the model's size: no weights in it.
  EXPECT_LT(fs::file_size(ResumePathOf(path)), fs::file_size(path) + 1024);

  const Checkpoint loaded = LoadCheckpoint(path);
  EXPECT_EQ(loaded.resume.step, 10);
  EXPECT_EQ(loaded.model.meta.training_step, 10);
  EXPECT_TRUE(loaded.model.tensors.at("inp.weight") == Model(10).tensors.at("inp.weight"));
  EXPECT_TRUE(loaded.resume.tensors.at("adam.v") == Resume(10).tensors.at("adam.v"));
  EXPECT_EQ(loaded.resume.state.at("rng"), "1 2 3");
}

TEST(Checkpoint, KilledBetweenResumeFileAndRenameIsFinishedOnLoad) {
  const std::string path = Fresh("between");
  SaveCheckpoint(path, Model(10), Resume(10));
  // The state a kill after step 2 of SaveCheckpoint leaves: M.next and M.resume of step 20.
  SaveCheckpoint(path + ".scratch", Model(20), Resume(20));
  fs::rename(path + ".scratch", NextModelPathOf(path));
  fs::rename(ResumePathOf(path + ".scratch"), ResumePathOf(path));
  EXPECT_EQ(LoadModelFile(path).meta.training_step, 10);

  const Checkpoint loaded = LoadCheckpoint(path);
  EXPECT_EQ(loaded.resume.step, 20);
  EXPECT_EQ(loaded.model.meta.training_step, 20);
  EXPECT_EQ(LoadModelFile(path).meta.training_step, 20);  // the rename was finished
  EXPECT_FALSE(fs::exists(NextModelPathOf(path)));
}

TEST(Checkpoint, KilledBeforeTheResumeFileKeepsThePreviousPair) {
  const std::string path = Fresh("before");
  SaveCheckpoint(path, Model(10), Resume(10));
  SaveModelFile(NextModelPathOf(path), Model(20));  // step 1 of the next checkpoint only
  const Checkpoint loaded = LoadCheckpoint(path);
  EXPECT_EQ(loaded.resume.step, 10);
  EXPECT_EQ(loaded.model.meta.training_step, 10);
  EXPECT_FALSE(fs::exists(NextModelPathOf(path)));  // the stale one is removed
}

TEST(Checkpoint, AResumeFileOfOtherWeightsIsRefusedNamingBothFiles) {
  const std::string path = Fresh("mismatch");
  SaveCheckpoint(path, Model(10), Resume(10));
  SaveModelFile(path, Model(30));  // e.g. the model file replaced by another run's
  try {
    LoadCheckpoint(path);
    FAIL() << "a mismatched pair was accepted";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(ResumePathOf(path) + " (step 10) belongs to other weights than " + path +
                        " (step 30)"),
              std::string::npos)
        << what;
  }
}

TEST(Checkpoint, VersionOneResumeFilesWithTheWeightsInsideStillLoad) {
  const std::string path = Fresh("version1");
  ResumeFile old = Resume(7);
  for (const auto& [name, tensor] : Model(7).tensors)
    old.tensors[name.rfind("norm.", 0) == 0 ? name : "weights." + name] = tensor;
  SaveResumeFile(ResumePathOf(path), old);  // no model file at all
  const Checkpoint loaded = LoadCheckpoint(path);
  EXPECT_EQ(loaded.resume.step, 7);
  EXPECT_EQ(loaded.resume.tensors.size(), 2u);
  EXPECT_TRUE(loaded.model.tensors.at("inp.weight") == Model(7).tensors.at("inp.weight"));
  EXPECT_TRUE(loaded.model.tensors.at(kNormInputStd) == Model(7).tensors.at(kNormInputStd));
}

TEST(Checkpoint, ModelTensorsInTheResumeStateAreRefused) {
  ResumeFile resume = Resume(1);
  resume.tensors["weights.inp.weight"] = HostTensor({1}, {1.0f});
  EXPECT_THROW(SaveCheckpoint(Fresh("refused"), Model(1), resume), Error);
}

TEST(Checkpoint, TheChecksumSeesNamesShapesAndValues) {
  const auto base = Model(1).tensors;
  auto renamed = base, reshaped = base, changed = base;
  renamed["inp.weight2"] = renamed.at("inp.weight");
  renamed.erase("inp.weight");
  reshaped.at("inp.weight").shape = {3, 4};
  changed.at("inp.weight").data[5] = 0.75f;
  const uint64_t c = TensorsChecksum(base);
  EXPECT_EQ(c, TensorsChecksum(Model(1).tensors));
  EXPECT_NE(c, TensorsChecksum(renamed));
  EXPECT_NE(c, TensorsChecksum(reshaped));
  EXPECT_NE(c, TensorsChecksum(changed));
}

}  // namespace
}  // namespace silk
