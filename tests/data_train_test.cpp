// silk::Train in-process on real LaFAN1 takes: what TrainResult reports matches the log and the
// model file; options that cannot work fail before training.

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <string>

#include "lib/model/model_average.h"
#include "lib/model/model_file.h"
#include "lib/render/svg_plot.h"
#include "lib/train/checkpoint.h"
#include "lib/train/trainer.h"
#include "lib/util/error.h"

namespace silk {
namespace {

namespace fs = std::filesystem;

const std::string kLafan = std::string(SILK_SHARED_DATA) + "/lafan1/";
const std::string kTmp = std::string(SILK_TEST_TMP) + "/data_train/";

TrainOptions TinyOptions(const std::string& name) {
  fs::create_directories(kTmp);
  TrainOptions o;
  o.data = {kLafan + "walk4_subject1.bvh", kLafan + "dance1_subject1.bvh",
            kLafan + "push1_subject2.bvh"};
  o.validation_takes = std::vector<std::string>{"push1_subject2"};
  o.sizes = ModelConfig::Preset("tiny", 1, 1);
  o.batch = 8;
  o.steps = 12;
  o.warmup = 5;
  o.log_every = 4;
  o.validate_every = 6;
  o.checkpoint_every = 6;
  o.validation_windows = 16;
  o.quiet = true;
  o.out = kTmp + name + ".safetensors";
  for (const char* suffix : {"", ".resume", ".log.csv"}) fs::remove_all(o.out + suffix);
  return o;
}

TEST(Train, ResultMatchesTheLogAndTheModelFile) {
  const TrainOptions o = TinyOptions("result");
  const TrainResult result = Train(o);
  EXPECT_FALSE(result.interrupted);
  EXPECT_EQ(result.step, 12);
  const CsvTable log = ReadCsvTable(LogPathOf(o.out));
  ASSERT_EQ(log.rows.size(), 3u);  // steps 4, 8, 12
  const std::vector<double>& last = log.rows.back();
  EXPECT_EQ(last[log.ColumnIndex("step")], 12);
  EXPECT_NEAR(result.last_loss, last[log.ColumnIndex("loss")], 1e-6);
  EXPECT_NEAR(result.last_validation, last[log.ColumnIndex("validation_loss")], 1e-6);
  EXPECT_GT(result.last_validation, 0);
  // Row 1 (step 4) is before the first validation (step 6).
  EXPECT_EQ(log.rows[0][log.ColumnIndex("validation_loss")], -1);
  EXPECT_GT(log.rows[1][log.ColumnIndex("validation_loss")], 0);

  const ModelFile model = LoadModelFile(o.out);
  EXPECT_EQ(model.meta.training_step, 12);
  EXPECT_EQ(model.meta.config.d_model, 64);
  EXPECT_EQ(model.meta.training_options.at("batch"), 8);
  // The normalisation stored is the one trained with: float32 values, std > 0.
  const HostTensor& std_in = model.tensors.at(kNormInputStd);
  EXPECT_EQ(std_in.element_count(), model.meta.config.d_in);
  for (float v : std_in.data) EXPECT_GT(v, 0);
  const ResumeFile resume = LoadResumeFile(ResumePathOf(o.out));
  EXPECT_EQ(resume.step, 12);
  // The resume file holds the optimiser state only and names the model file's tensors.
  EXPECT_EQ(resume.tensors.count(kNormInputStd), 0u);
  EXPECT_TRUE(LoadCheckpoint(o.out).model.tensors.at(kNormInputStd) == std_in);
  EXPECT_NEAR(resume.state.at("validation_loss").get<double>(), result.last_validation, 1e-12);

  // Resuming with another feature layout (no velocities) is refused, naming the checkpoint.
  TrainOptions other = o;
  other.resume = true;
  other.steps = 14;
  other.data_options.velocity = VelocityMode::kNone;
  try {
    Train(other);
    FAIL() << "resumed with another feature layout";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(ResumePathOf(o.out)), std::string::npos) << e.what();
  }
  EXPECT_EQ(LoadModelFile(o.out).meta.training_step, 12);  // untouched

  // Resuming to the same total does no step and leaves the same weights.
  TrainOptions same = o;
  same.resume = true;
  const TrainResult again = Train(same);
  EXPECT_EQ(again.step, 12);
  const ModelFile rewritten = LoadModelFile(o.out);
  for (const auto& [name, tensor] : model.tensors)
    EXPECT_TRUE(tensor == rewritten.tensors.at(name)) << name;
}

TEST(Train, KeepCheckpointsKeepsEachCheckpointsModelFileForAveraging) {
  TrainOptions o = TinyOptions("kept");
  o.keep_checkpoints = true;
  o.checkpoint_every = 4;
  for (int64_t step : {4, 8, 12}) fs::remove_all(KeptCheckpointPathOf(o.out, step));
  Train(o);
  EXPECT_EQ(KeptCheckpointPathOf(o.out, 8), kTmp + "kept.step-8.safetensors");
  EXPECT_EQ(KeptCheckpointPathOf("run/m", 8), "run/m.step-8");
  std::vector<ModelFile> kept;
  std::vector<std::string> names;
  for (int64_t step : {4, 8, 12}) {
    names.push_back(KeptCheckpointPathOf(o.out, step));
    kept.push_back(LoadModelFile(names.back()));
    EXPECT_EQ(kept.back().meta.training_step, step);
    EXPECT_FALSE(fs::exists(names.back() + ".resume"));
  }
  // The last copy is the checkpoint itself; the steps in between are other weights.
  const ModelFile last = LoadModelFile(o.out);
  for (const auto& [name, tensor] : last.tensors) EXPECT_EQ(kept[2].tensors.at(name), tensor);
  EXPECT_FALSE(kept[0].tensors.at("inp.weight") == kept[2].tensors.at("inp.weight"));
  const ModelFile mean = AverageModels(kept, names);
  EXPECT_EQ(mean.meta.training_options.at("averaged_steps"), nlohmann::json({4, 8, 12}));
  // Without the switch nothing is kept.
  TrainOptions plain = TinyOptions("not_kept");
  plain.checkpoint_every = 4;
  Train(plain);
  EXPECT_FALSE(fs::exists(KeptCheckpointPathOf(plain.out, 4)));
}

TEST(Train, BadOptionsFailWithoutWritingFiles) {
  TrainOptions o = TinyOptions("refused");
  o.data_options.window_offset = 0;
  EXPECT_THROW(Train(o), Error);
  o = TinyOptions("refused");
  o.batch = 0;
  EXPECT_THROW(Train(o), Error);
  o = TinyOptions("refused");
  o.validation_takes = std::vector<std::string>{"no_such_take"};
  EXPECT_THROW(Train(o), Error);
  EXPECT_FALSE(fs::exists(o.out));
  EXPECT_FALSE(fs::exists(ResumePathOf(o.out)));
}

}  // namespace
}  // namespace silk
