// The trainer's state in a resume file (lib/train/resume_state.h): written and read back
// unchanged, an older checkpoint's missing keys read as what it did, and a damaged state one
// error naming the file and the key. Also how a resumed run's options meet that state
// (lib/train/reconcile.h) and the log a resumed run keeps (lib/train/training_log.h).

#include <gtest/gtest.h>

#include <fstream>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "lib/train/reconcile.h"
#include "lib/train/resume_state.h"
#include "lib/train/training_log.h"
#include "lib/util/atomic_file.h"
#include "lib/util/error.h"
#include "tests/test_util.h"

namespace silk {
namespace {

const std::string kPath = "/runs/m.safetensors.resume";

ResumeState SomeState() {
  ResumeState s;
  s.config = {{"d_model", 64}, {"preset", "tiny"}};
  s.feature_layout = {{"pose_space", "root"}, {"d_in", 404}};
  s.rng.seed(7);
  s.rng.discard(1000);
  s.sampler = {3, 1234};
  s.max_missing = 45;
  s.mirror = true;
  s.gap_draw = GapDraw::kInverse;
  s.dropout = 0.1;
  s.seed = 11;
  s.adam_step = 120;
  s.validation_loss = 0.25;
  s.validation_position_error = 6.5;
  s.elapsed_seconds = 321.5;
  return s;
}

void ExpectSame(const ResumeState& a, const ResumeState& b) {
  EXPECT_EQ(a.config, b.config);
  EXPECT_EQ(a.feature_layout, b.feature_layout);
  EXPECT_TRUE(a.rng == b.rng);
  EXPECT_EQ(a.sampler.epoch, b.sampler.epoch);
  EXPECT_EQ(a.sampler.index, b.sampler.index);
  EXPECT_EQ(a.max_missing, b.max_missing);
  EXPECT_EQ(a.mirror, b.mirror);
  EXPECT_EQ(a.gap_draw, b.gap_draw);
  EXPECT_EQ(a.dropout, b.dropout);
  EXPECT_TRUE(a.seed == b.seed);
  EXPECT_TRUE(a.adam_step == b.adam_step);
  EXPECT_EQ(a.validation_loss, b.validation_loss);
  EXPECT_EQ(a.validation_position_error, b.validation_position_error);
  EXPECT_EQ(a.elapsed_seconds, b.elapsed_seconds);
}

// The one-line message ParseResumeState throws for `state`, "" when it throws none.
std::string ErrorOf(const nlohmann::json& state) {
  const std::string message = test::ErrorOf([&] { ParseResumeState(state, kPath); });
  return message == "(no error)" ? "" : message;
}

TEST(ResumeState, RoundTripThroughJsonTextKeepsEveryField) {
  const ResumeState state = SomeState();
  const nlohmann::json json = ResumeStateJson(state);
  for (const char* key : {"config", "feature_layout", "rng", "sampler_epoch", "sampler_index",
                          "max_missing", "mirror", "gap_draw", "dropout", "seed", "adam_step",
                          "validation_loss", "validation_position_error", "elapsed_seconds"})
    EXPECT_TRUE(json.contains(key)) << key;
  EXPECT_EQ(json.size(), 14u);
  EXPECT_EQ(json.at("gap_draw"), "inverse");
  // Through the text a resume file holds, with the key SaveCheckpoint adds.
  nlohmann::json stored = nlohmann::json::parse(json.dump());
  stored["model_checksum"] = "0123456789abcdef";
  const ResumeState back = ParseResumeState(stored, kPath);
  ExpectSame(back, state);
  // The generator goes on drawing the same numbers.
  std::mt19937_64 a = state.rng, b = back.rng;
  for (int i = 0; i < 5; ++i) EXPECT_EQ(a(), b());
  EXPECT_EQ(ResumeStateJson(back).dump(), json.dump());
}

TEST(ResumeState, AnOlderCheckpointsMissingKeysReadAsWhatItDid) {
  nlohmann::json json = ResumeStateJson(SomeState());
  for (const char* key : {"max_missing", "mirror", "gap_draw", "dropout", "seed", "adam_step",
                          "validation_loss", "validation_position_error", "elapsed_seconds"})
    json.erase(key);
  const ResumeState s = ParseResumeState(json, kPath);
  EXPECT_EQ(s.max_missing, kMaxMissing);
  EXPECT_FALSE(s.mirror);
  EXPECT_EQ(s.gap_draw, GapDraw::kUniform);
  EXPECT_EQ(s.dropout, 0.0);
  EXPECT_FALSE(s.seed);
  EXPECT_FALSE(s.adam_step);
  EXPECT_EQ(s.validation_loss, -1.0);
  EXPECT_EQ(s.validation_position_error, -1.0);
  EXPECT_EQ(s.elapsed_seconds, 0.0);
  EXPECT_EQ(s.sampler.epoch, 3u);
  EXPECT_EQ(ErrorOf(json), "");
}

TEST(ResumeState, AMissingOrIllTypedKeyIsOneLineNamingTheFileAndTheKey) {
  const nlohmann::json good = ResumeStateJson(SomeState());
  const std::vector<std::pair<std::function<void(nlohmann::json&)>, std::string>> cases = {
      {[](nlohmann::json& s) { s.erase("config"); }, "config is missing"},
      {[](nlohmann::json& s) { s.erase("rng"); }, "rng is missing"},
      {[](nlohmann::json& s) { s.erase("sampler_index"); }, "sampler_index is missing"},
      {[](nlohmann::json& s) { s["config"] = 3; }, "config 3 is not an object"},
      {[](nlohmann::json& s) { s["feature_layout"] = nullptr; },
       "feature_layout null is not a layout"},
      {[](nlohmann::json& s) { s["rng"] = 5; }, "rng 5 is not a string"},
      {[](nlohmann::json& s) { s["rng"] = "garbage"; }, "rng is not a generator state"},
      {[](nlohmann::json& s) { s["sampler_epoch"] = "x"; },
       "sampler_epoch \"x\" is not a non-negative integer"},
      {[](nlohmann::json& s) { s["sampler_index"] = -1; },
       "sampler_index -1 is not a non-negative integer"},
      {[](nlohmann::json& s) { s["max_missing"] = 4.5; }, "max_missing 4.5 is not an integer"},
      {[](nlohmann::json& s) { s["mirror"] = "yes"; }, "mirror \"yes\" is not true or false"},
      {[](nlohmann::json& s) { s["gap_draw"] = "short"; },
       "gap_draw \"short\" is not \"uniform\" or \"inverse\""},
      {[](nlohmann::json& s) { s["dropout"] = 1.5; }, "dropout 1.5 is not a probability in [0, 1)"},
      {[](nlohmann::json& s) { s["seed"] = "1"; }, "seed \"1\" is not a non-negative integer"},
      {[](nlohmann::json& s) { s["adam_step"] = true; }, "adam_step true is not an integer"},
      {[](nlohmann::json& s) { s["elapsed_seconds"] = "1 h"; },
       "elapsed_seconds \"1 h\" is not a number"}};
  for (const auto& [damage, message] : cases) {
    nlohmann::json damaged = good;
    damage(damaged);
    EXPECT_EQ(ErrorOf(damaged), kPath + ": " + message + " (a damaged resume file)");
  }
  EXPECT_EQ(ErrorOf(nlohmann::json::array()),
            kPath + ": the state is not a JSON object (a damaged resume file)");
  // The first bad key in the schema's order is the one named.
  nlohmann::json two = good;
  two["mirror"] = 1;
  two["sampler_epoch"] = -2;
  EXPECT_EQ(ErrorOf(two),
            kPath + ": sampler_epoch -2 is not a non-negative integer (a damaged resume file)");
}

TEST(ResumeState, AResumedRunKeepsTheCheckpointsSettingsUnlessGivenAndSaysSo) {
  std::vector<std::string> said;
  const SayLine say = [&](const std::string& line) { said.push_back(line); };
  ResumeState s = SomeState();
  // A new run: the defaults, nothing said.
  EXPECT_EQ(GapDrawOfRun(std::nullopt, nullptr, say), GapDraw::kInverse);
  EXPECT_EQ(DropoutOfRun(std::nullopt, nullptr, say), 0.0);
  EXPECT_EQ(DropoutOfRun(0.3, nullptr, say), 0.3);
  EXPECT_TRUE(said.empty());
  // Resumed: the checkpoint's, or the option with a line.
  EXPECT_EQ(GapDrawOfRun(std::nullopt, &s, say), GapDraw::kInverse);
  EXPECT_EQ(DropoutOfRun(std::nullopt, &s, say), 0.1);
  EXPECT_TRUE(said.empty());
  EXPECT_EQ(GapDrawOfRun(GapDraw::kUniform, &s, say), GapDraw::kUniform);
  EXPECT_EQ(DropoutOfRun(0.2, &s, say), 0.2);
  ASSERT_EQ(said.size(), 2u);
  EXPECT_EQ(said[0],
            "the checkpoint drew its gap lengths inverse; going on with --gap-draw uniform");
  EXPECT_EQ(said[1], "the checkpoint trained with dropout 0.1; going on with --dropout 0.2");
  said.clear();
  // The data order goes on where it was, or at the next epoch when the windows are others.
  WindowSampler::Position p = ResumedSamplerPosition(s, true, 45, 57, say);
  EXPECT_EQ(p.epoch, 3u);
  EXPECT_EQ(p.index, 1234u);
  EXPECT_TRUE(said.empty());
  p = ResumedSamplerPosition(s, false, 45, 57, say);
  EXPECT_EQ(p.epoch, 4u);
  EXPECT_EQ(p.index, 0u);
  p = ResumedSamplerPosition(s, true, 30, 42, say);
  EXPECT_EQ(p.epoch, 4u);
  EXPECT_EQ(p.index, 0u);
  ASSERT_EQ(said.size(), 2u);
  EXPECT_EQ(said[0], "the checkpoint was trained with --mirror; going on without it (a new epoch)");
  EXPECT_EQ(said[1],
            "the checkpoint was trained with --max-missing 45; going on with 30 (42-frame "
            "windows, a new epoch)");
  // Sizes and layout must be the run's.
  EXPECT_NO_THROW(CheckCheckpointFitsRun(s, s.config, s.feature_layout, kPath));
  EXPECT_THROW(CheckCheckpointFitsRun(s, {{"d_model", 256}}, s.feature_layout, kPath), Error);
  EXPECT_THROW(CheckCheckpointFitsRun(s, s.config, {{"pose_space", "local"}}, kPath), Error);
}

TEST(TrainingLog, AResumedRunKeepsTheWholeRowsUpToItsStep) {
  const std::string path = (test::FreshTestDir("training_log") / "m.log.csv").string();
  const std::string header = std::string(TrainingLog::kHeader) + "\n";
  {
    TrainingLog log;
    log.Open(path, -1);
    for (int step : {5, 10, 15}) log.Append({step, 0.5, -1, -1, 1e-3, 0.25, 100, 1.5 * step});
  }
  const std::string rows = ReadWholeFile(path);
  EXPECT_EQ(rows.substr(0, header.size()), header);
  EXPECT_NE(rows.find("\n5,0.500000,-1.000000,-1.0000,1.000000e-03,0.2500,100.0,7.5\n"),
            std::string::npos)
      << rows;
  // A row cut short by a kill and a foreign line are dropped; rows after step 10 too.
  std::ofstream(path, std::ios::app) << "20,0.4\nnot,a,row,of,this,log,at,all\n";
  {
    TrainingLog log;
    log.Open(path, 10);
  }
  const std::string kept = ReadWholeFile(path);
  EXPECT_EQ(kept, header + rows.substr(header.size(), rows.find("\n15,") + 1 - header.size()));
  // A new run starts the log anew.
  {
    TrainingLog log;
    log.Open(path, -1);
  }
  EXPECT_EQ(ReadWholeFile(path), header);
}

}  // namespace
}  // namespace silk
