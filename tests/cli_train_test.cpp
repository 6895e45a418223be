// silk train end to end: the loss falls, resume equals an uninterrupted run, kill -9 and SIGINT
// leave loadable checkpoints, bad data fails cleanly, same seed gives the same weights. Real
// LaFAN1 takes (../shared/data), the tiny preset, small batches, few steps.

#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "lib/model/model_file.h"
#include "lib/render/svg_plot.h"
#include "lib/util/atomic_file.h"
#include "tests/cli_harness.h"

namespace silk {
namespace {

namespace fs = std::filesystem;

const std::string kSilk = test::SilkExecutable();  // $SILK_UNDER_TEST or this build's
const std::string kLafan = std::string(SILK_SHARED_DATA) + "/lafan1/";
const std::string kWalk = kLafan + "walk4_subject1.bvh";
const std::string kDance = kLafan + "dance1_subject1.bvh";
const std::string kPush = kLafan + "push1_subject2.bvh";
const std::string kBandai2 =
    std::string(SILK_SHARED_DATA) + "/bandai-namco-1/dataset-1_walk_normal_001.bvh";
const std::string kBandai =
    std::string(SILK_SHARED_DATA) + "/bandai-namco-1/dataset-1_bow_active_001.bvh";
const std::string kTmp = std::string(SILK_TEST_TMP) + "/cli_train/";
// Features of the three takes, shared by the runs through a symlinked M.cache (cache entries
// are written atomically, so runs in parallel may fill it together).
const std::string kSharedCache = kTmp + "shared.cache";

// Two training takes and one validation take, the tiny model, batch 16.
const std::string kData = "train --data " + kWalk + " " + kDance + " " + kPush +
                          " --validation-takes push1_subject2 --preset tiny --batch 16 --warmup 20 "
                          "--validation-windows 48";

struct Result {
  int exit_code = -1;
  std::string err;
};

// Runs "ENVIRONMENT silk ARGS" (ARGS starting with the command) through bash, stderr into a
// file.
Result Silk(const std::string& args, const std::string& name, const std::string& environment = "") {
  const std::string stderr_path = kTmp + name + ".stderr";
  const std::string command = "bash -c 'set -o pipefail; " + environment + " " + kSilk + " " +
                              args + "' 2>" + stderr_path + " >/dev/null";
  const int status = std::system(command.c_str());
  Result result;
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  result.err = ReadWholeFile(stderr_path);
  return result;
}

// A fresh model path in the scratch folder, its side files removed and its cache linked to the
// shared one.
std::string FreshModel(const std::string& name) {
  fs::create_directories(kSharedCache);
  const std::string model = kTmp + name + ".safetensors";
  for (const char* suffix : {"", ".resume", ".log.csv", ".cache"}) fs::remove_all(model + suffix);
  fs::create_directory_symlink(kSharedCache, model + ".cache");
  return model;
}

// Starts "silk ARGS..." in the background (no shell), stderr into `stderr_path`.
pid_t Spawn(const std::vector<std::string>& args, const std::string& stderr_path) {
  const pid_t pid = fork();
  if (pid == 0) {
    const int err = open(stderr_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int null = open("/dev/null", O_WRONLY);
    dup2(err, 2);
    dup2(null, 1);
    std::vector<char*> argv;
    argv.push_back(const_cast<char*>(kSilk.c_str()));
    for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    execv(kSilk.c_str(), argv.data());
    _exit(127);
  }
  return pid;
}

std::vector<std::string> Words(const std::string& text) {
  std::istringstream in(text);
  std::vector<std::string> words;
  std::string w;
  while (in >> w) words.push_back(w);
  return words;
}

bool WaitForFile(const std::string& path, double seconds) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < end) {
    if (fs::exists(path)) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

int LineCount(const std::string& text) {
  int lines = 0;
  for (char c : text) lines += c == '\n';
  return lines;
}

void ExpectSameTensors(const std::map<std::string, HostTensor>& a,
                       const std::map<std::string, HostTensor>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (const auto& [name, tensor] : a) {
    ASSERT_EQ(b.count(name), 1u) << name;
    EXPECT_TRUE(tensor == b.at(name)) << name << " differs";
  }
}

CsvTable Log(const std::string& model) { return ReadCsvTable(model + ".log.csv"); }

std::vector<int64_t> LoggedSteps(const CsvTable& log) {
  std::vector<int64_t> steps;
  for (const auto& row : log.rows) steps.push_back(static_cast<int64_t>(row[0]));
  return steps;
}

TEST(CliTrain, TinyModelLossAndValidationLossFall) {
  const std::string model = FreshModel("falls");
  const Result r =
      Silk(kData + " --steps 300 --log-every 25 --validate-every 50 -o " + model, "falls");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const CsvTable log = Log(model);
  const int loss = log.ColumnIndex("loss"), validation = log.ColumnIndex("validation_loss"),
            position = log.ColumnIndex("validation_position_error");
  ASSERT_GE(loss, 0);
  ASSERT_GE(validation, 0);
  ASSERT_GE(position, 0);
  ASSERT_EQ(LoggedSteps(log).size(), 12u);
  EXPECT_EQ(LoggedSteps(log).back(), 300);
  // Before the first validation (step 50) the column holds -1.
  EXPECT_EQ(log.rows[0][validation], -1);
  const auto& first_validated = log.rows[1];  // step 50
  const auto& last = log.rows.back();
  EXPECT_EQ(first_validated[0], 50);
  EXPECT_LT(last[validation], 0.8 * first_validated[validation]);
  EXPECT_LT(last[position], first_validated[position]);
  EXPECT_LT(last[loss], 0.7 * log.rows[0][loss]);
  // The model file is loadable and records the run.
  const ModelFile file = LoadModelFile(model);
  EXPECT_EQ(file.meta.training_step, 300);
  EXPECT_EQ(file.meta.config.preset, "tiny");
  EXPECT_EQ(file.meta.training_options.at("validation_takes"),
            nlohmann::json::array({"push1_subject2"}));
  EXPECT_NE(r.err.find("step 300/300"), std::string::npos) << r.err;

  // silk plot draws this log: one training-loss point per row.
  const std::string svg_path = kTmp + "falls.svg";
  const Result plot = Silk("plot " + model + ".log.csv -o " + svg_path, "falls-plot");
  ASSERT_EQ(plot.exit_code, 0) << plot.err;
  const std::string svg = ReadWholeFile(svg_path);
  const size_t at = svg.find("data-label=\"training loss\"");
  ASSERT_NE(at, std::string::npos);
  const size_t begin = svg.find("points=\"", at) + 8;
  const std::string points = svg.substr(begin, svg.find('"', begin) - begin);
  EXPECT_EQ(Words(points).size(), log.rows.size());
}

TEST(CliTrain, ResumedRunEqualsUninterruptedRun) {
  const std::string common = kData + " --checkpoint-every 20 --log-every 1 --validate-every 20 ";
  const std::string a = FreshModel("whole");
  const std::string b = FreshModel("resumed");
  Result r = Silk(common + "--steps 40 -o " + a, "whole");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = Silk(common + "--steps 20 -o " + b, "resumed-1");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(LoadModelFile(b).meta.training_step, 20);
  r = Silk(common + "--steps 40 --resume -o " + b, "resumed-2");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("resuming"), std::string::npos) << r.err;

  const ModelFile whole = LoadModelFile(a), resumed = LoadModelFile(b);
  EXPECT_EQ(whole.meta.training_step, 40);
  EXPECT_EQ(resumed.meta.training_step, 40);
  ExpectSameTensors(whole.tensors, resumed.tensors);
  const ResumeFile whole_state = LoadResumeFile(a + ".resume");
  const ResumeFile resumed_state = LoadResumeFile(b + ".resume");
  EXPECT_EQ(resumed_state.step, 40);
  ExpectSameTensors(whole_state.tensors, resumed_state.tensors);

  // The resumed log has the rows 1..40 once, with the same losses as the whole run.
  const CsvTable whole_log = Log(a), resumed_log = Log(b);
  std::vector<int64_t> expected;
  for (int s = 1; s <= 40; ++s) expected.push_back(s);
  EXPECT_EQ(LoggedSteps(resumed_log), expected);
  ASSERT_EQ(LoggedSteps(whole_log), expected);
  // The training time continues across the resume.
  const int elapsed = resumed_log.ColumnIndex("elapsed_seconds");
  EXPECT_GE(resumed_log.rows[20][elapsed], resumed_log.rows[19][elapsed]);
  for (const char* column : {"loss", "validation_loss", "validation_position_error", "lr"}) {
    const int c = whole_log.ColumnIndex(column);
    for (size_t i = 0; i < 40; ++i)
      EXPECT_EQ(whole_log.rows[i][c], resumed_log.rows[i][c]) << column << " at step " << i + 1;
  }
}

TEST(CliTrain, KilledRunLeavesLoadableCheckpointThatResumes) {
  const std::string model = FreshModel("killed");
  std::vector<std::string> args = Words(kData +
                                        " --steps 100000 --checkpoint-every 10 --log-every 5 "
                                        "--validate-every 1000000 -o " +
                                        model);
  const pid_t pid = Spawn(args, kTmp + "killed.stderr");
  ASSERT_GT(pid, 0);
  // The model file is written after the resume file: once it is there, both are.
  const bool appeared = WaitForFile(model, 120);
  std::this_thread::sleep_for(std::chrono::milliseconds(150));  // maybe mid-way through the next
  kill(pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(appeared) << ReadWholeFile(kTmp + "killed.stderr");
  ASSERT_TRUE(WIFSIGNALED(status));

  const ModelFile file = LoadModelFile(model);
  const ResumeFile resume = LoadResumeFile(model + ".resume");
  EXPECT_GE(resume.step, 10);
  EXPECT_EQ(resume.step % 10, 0);
  EXPECT_GE(resume.step, file.meta.training_step);  // the resume file is written first

  // A kill in the middle of writing a row leaves it cut short; make sure of one (and a blank
  // line): the resumed run must drop them, not trip over them.
  std::ofstream(model + ".log.csv", std::ios::app) << "\n1";

  const int64_t target = resume.step + 10;
  const Result r = Silk(kData + " --steps " + std::to_string(target) +
                            " --checkpoint-every 10 --log-every 5 --validate-every 1000000 "
                            "--resume -o " +
                            model,
                        "killed-resume");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("at step " + std::to_string(resume.step)), std::string::npos) << r.err;
  EXPECT_EQ(LoadModelFile(model).meta.training_step, target);
  // The log rows after the checkpoint (made before the kill) were dropped and made again.
  const std::vector<int64_t> steps = LoggedSteps(Log(model));
  ASSERT_FALSE(steps.empty());
  for (size_t i = 0; i < steps.size(); ++i) EXPECT_EQ(steps[i], int64_t(5 * (i + 1)));
  EXPECT_EQ(steps.back(), target);
}

// Starts a long run, waits until `ready` (a file) exists, sends SIGINT, and checks: exit code
// 130, "interrupted: checkpoint written at step N", the model and resume files at step N, the
// log's last row at step N. Returns N.
int64_t InterruptAndCheck(const std::string& name, const std::string& options,
                          const std::function<bool()>& ready) {
  const std::string model = FreshModel(name);
  const std::string stderr_path = kTmp + name + ".stderr";
  const pid_t pid =
      Spawn(Words(kData + " --steps 100000 " + options + " -o " + model), stderr_path);
  EXPECT_GT(pid, 0);
  if (pid <= 0) return -1;
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  bool is_ready = false, exited = false;
  int status = 0;
  while (!(is_ready = ready()) && std::chrono::steady_clock::now() < end &&
         !(exited = waitpid(pid, &status, WNOHANG) == pid))
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  if (!exited) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    kill(pid, SIGINT);
    waitpid(pid, &status, 0);
  }
  const std::string err = ReadWholeFile(stderr_path);
  EXPECT_TRUE(is_ready) << err;
  EXPECT_TRUE(WIFEXITED(status)) << err;
  EXPECT_EQ(WEXITSTATUS(status), 130) << err;
  const std::string said = "interrupted: checkpoint written at step ";
  const size_t at = err.find(said);
  EXPECT_NE(at, std::string::npos) << err;
  if (at == std::string::npos) return -1;
  const int64_t stopped = std::stoll(err.substr(at + said.size()));
  const ResumeFile resume = LoadResumeFile(model + ".resume");
  const ModelFile file = LoadModelFile(model);
  EXPECT_EQ(resume.step, stopped);
  EXPECT_EQ(file.meta.training_step, stopped);
  EXPECT_EQ(LoggedSteps(Log(model)).back(), stopped);  // the last row is the stopping step
  return stopped;
}

TEST(CliTrain, SigintWritesCheckpointAtTheStepItStoppedAndExits130) {
  const std::string model = kTmp + "sigint.safetensors";
  // Once the first checkpoint is there, the loop (and its signal handler) runs.
  const int64_t stopped =
      InterruptAndCheck("sigint", "--checkpoint-every 7 --log-every 5 --validate-every 1000000",
                        [&] { return fs::exists(model); });
  EXPECT_GE(stopped, 7);
}

TEST(CliTrain, SigintDuringValidationStillCheckpointsTheStoppingStep) {
  // Validation every step takes most of the time, so the signal most likely arrives during
  // one; no periodic checkpoint, so the only checkpoint is the one the interrupt writes.
  const std::string log = kTmp + "sigint-validation.safetensors.log.csv";
  const int64_t stopped = InterruptAndCheck(
      "sigint-validation", "--checkpoint-every 100000 --log-every 1 --validate-every 1",
      [&] { return fs::exists(log) && LineCount(ReadWholeFile(log)) >= 3; });
  EXPECT_GE(stopped, 2);
}

// --max-missing: a run resumed with another longest gap says so, goes on from the weights and
// records the new value; a value outside 5..120 is one error line and no files.
TEST(CliTrain, ResumeWithLongerTrainingGaps) {
  const std::string model = FreshModel("max-missing");
  const std::string args = kData + " --log-every 1 --validate-every 1000 -o " + model;
  Result r = Silk(args + " --steps 3", "max-missing-1");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(LoadModelFile(model).meta.training_options.at("max_missing"), 30);
  EXPECT_EQ(LoadResumeFile(model + ".resume").state.at("max_missing"), 30);
  r = Silk(args + " --steps 6 --resume --max-missing 45", "max-missing-2");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("the checkpoint was trained with --max-missing 30; going on with 45 "
                       "(57-frame windows, a new epoch)"),
            std::string::npos)
      << r.err;
  const ModelFile file = LoadModelFile(model);
  EXPECT_EQ(file.meta.training_step, 6);
  EXPECT_EQ(file.meta.training_options.at("max_missing"), 45);
  EXPECT_EQ(LoadResumeFile(model + ".resume").state.at("max_missing"), 45);
  EXPECT_EQ(LoggedSteps(Log(model)), (std::vector<int64_t>{1, 2, 3, 4, 5, 6}));
  // Shorter gaps than the validation's longest (30): validated at 5 and 15 only.
  r = Silk(kData + " --log-every 1 --validate-every 1 -o " + model +
               " --steps 8 --resume --max-missing 20",
           "max-missing-3");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(LoadModelFile(model).meta.training_options.at("max_missing"), 20);

  for (const char* bad : {"4", "121"}) {
    const std::string other = FreshModel("max-missing-bad");
    r = Silk(kData + " --steps 3 --max-missing " + bad + " -o " + other, "max-missing-bad");
    EXPECT_NE(r.exit_code, 0);
    EXPECT_EQ(LineCount(r.err), 1) << r.err;
    EXPECT_NE(r.err.find(std::string("--max-missing must be in 5..120, not ") + bad),
              std::string::npos)
        << r.err;
    EXPECT_FALSE(fs::exists(other));
  }
}

// --mirror: twice the training windows (each training take mirrored too), the validation windows
// unchanged, recorded in the model and the resume file; auto (the default) mirrors LaFAN1 and a
// resumed run keeps its checkpoint's setting; a resume with the other setting starts a new epoch;
// a rig whose sides are not mirror images (Bandai Namco's) trains unmirrored under auto (one line
// saying so) and is one error line and no output with --mirror on.
TEST(CliTrain, MirrorDoublesTheTrainingWindowsAndRefusesAnAsymmetricRig) {
  const std::string plain = FreshModel("mirror-off"), mirrored = FreshModel("mirror-on"),
                    automatic = FreshModel("mirror-auto");
  const std::string args = kData + " --log-every 1 --validate-every 1000 ";
  Result r = Silk(args + "--steps 1 --mirror off -o " + plain, "mirror-off");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = Silk(args + "--steps 2 --mirror -o " + mirrored, "mirror-on");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = Silk(args + "--steps 1 -o " + automatic, "mirror-auto");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json a = LoadModelFile(plain).meta.training_options;
  const nlohmann::json b = LoadModelFile(mirrored).meta.training_options;
  const nlohmann::json c = LoadModelFile(automatic).meta.training_options;
  EXPECT_GT(a.at("train_windows").get<int>(), 100);
  EXPECT_EQ(b.at("train_windows").get<int>(), 2 * a.at("train_windows").get<int>());
  EXPECT_EQ(c.at("train_windows"), b.at("train_windows"));
  EXPECT_EQ(b.at("validation_windows"), a.at("validation_windows"));
  EXPECT_EQ(b.at("mirror"), true);
  EXPECT_EQ(c.at("mirror"), true);
  EXPECT_FALSE(a.contains("mirror"));
  EXPECT_EQ(LoadResumeFile(mirrored + ".resume").state.at("mirror"), true);
  // auto on resume: as the checkpoint, so neither run changes its windows.
  r = Silk(args + "--steps 2 --resume -o " + plain, "mirror-off-resume");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err.find("--mirror;"), std::string::npos) << r.err;
  EXPECT_EQ(LoadResumeFile(plain + ".resume").state.at("mirror"), false);
  r = Silk(args + "--steps 3 --resume -o " + mirrored, "mirror-resume");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err.find("--mirror;"), std::string::npos) << r.err;
  EXPECT_EQ(LoadResumeFile(mirrored + ".resume").state.at("mirror"), true);
  r = Silk(args + "--steps 4 --resume --mirror off -o " + mirrored, "mirror-resume-off");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("the checkpoint was trained with --mirror; going on without it (a new "
                       "epoch)"),
            std::string::npos)
      << r.err;
  EXPECT_EQ(LoadResumeFile(mirrored + ".resume").state.at("mirror"), false);

  const std::string bandai = FreshModel("mirror-bandai");
  r = Silk("train --data " + kBandai + " --preset tiny --batch 4 --steps 5 --mirror -o " + bandai,
           "mirror-bandai");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(LineCount(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("--mirror: the skeleton is not left/right symmetric: the rest offset of"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(bandai));
  EXPECT_FALSE(fs::exists(bandai + ".resume"));
  r = Silk("train --data " + kBandai + " --preset tiny --batch 4 --steps 1 -o " + bandai,
           "mirror-bandai-auto");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("training without mirrored takes (--mirror auto): the skeleton is not "
                       "left/right symmetric"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(LoadModelFile(bandai).meta.training_options.contains("mirror"));
  fs::remove(bandai);
  r = Silk("train --data " + kBandai + " --preset tiny --steps 1 --mirror sometimes -o " + bandai,
           "mirror-bad");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(LineCount(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("--mirror 'sometimes': expected auto, on or off"), std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(bandai));
}

// --gap-draw: inverse, the default of a new run, draws other gap lengths than uniform, so other
// weights from the same start and windows; the choice is in the model's options and the resume
// file, and a resumed run keeps its checkpoint's unless told.
TEST(CliTrain, GapDrawInverseIsTheDefaultIsRecordedKeptOnResumeAndChangesTheTraining) {
  const std::string uniform = FreshModel("gap-uniform"), inverse = FreshModel("gap-inverse"),
                    automatic = FreshModel("gap-default");
  const std::string args = kData + " --log-every 1 --validate-every 1000 --mirror off ";
  Result r = Silk(args + "--steps 3 --gap-draw uniform -o " + uniform, "gap-uniform");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = Silk(args + "--steps 3 --gap-draw inverse -o " + inverse, "gap-inverse");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = Silk(args + "--steps 3 -o " + automatic, "gap-default");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const ModelFile a = LoadModelFile(uniform), b = LoadModelFile(inverse),
                  c = LoadModelFile(automatic);
  EXPECT_EQ(a.meta.training_options.at("gap_draw"), "uniform");
  EXPECT_EQ(b.meta.training_options.at("gap_draw"), "inverse");
  EXPECT_EQ(c.meta.training_options.at("gap_draw"), "inverse");
  EXPECT_EQ(a.meta.training_options.at("train_windows"),
            b.meta.training_options.at("train_windows"));
  EXPECT_EQ(LoadResumeFile(uniform + ".resume").state.at("gap_draw"), "uniform");
  EXPECT_EQ(LoadResumeFile(inverse + ".resume").state.at("gap_draw"), "inverse");
  // Same seed, same windows: only the gap lengths differ, and with them the weights.
  const std::string name = "layers.0.f1.weight";
  ASSERT_TRUE(a.tensors.count(name)) << name;
  EXPECT_NE(a.tensors.at(name).data, b.tensors.at(name).data);
  EXPECT_EQ(c.tensors.at(name).data, b.tensors.at(name).data);  // the default is inverse

  // Resumed without the option: as the checkpoint drew, whichever it was.
  r = Silk(args + "--steps 4 --resume -o " + uniform, "gap-uniform-resume");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err.find("gap lengths"), std::string::npos) << r.err;
  EXPECT_EQ(LoadResumeFile(uniform + ".resume").state.at("gap_draw"), "uniform");
  r = Silk(args + "--steps 4 --resume -o " + inverse, "gap-inverse-resume");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err.find("gap lengths"), std::string::npos) << r.err;
  EXPECT_EQ(LoadModelFile(inverse).meta.training_options.at("gap_draw"), "inverse");
  r = Silk(args + "--steps 5 --resume --gap-draw uniform -o " + inverse, "gap-inverse-to-uniform");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("the checkpoint drew its gap lengths inverse; going on with --gap-draw "
                       "uniform"),
            std::string::npos)
      << r.err;
  EXPECT_EQ(LoadResumeFile(inverse + ".resume").state.at("gap_draw"), "uniform");
  EXPECT_EQ(LoadModelFile(inverse).meta.training_options.at("gap_draw"), "uniform");

  const std::string bad = FreshModel("gap-bad");
  r = Silk(args + "--steps 1 --gap-draw short -o " + bad, "gap-bad");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(LineCount(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("--gap-draw 'short': expected uniform or inverse"), std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(bad));
}

TEST(CliTrain, LrCooldownScalesTheLastStepsRateDownLinearlyAndIsRecorded) {
  const std::string plain = FreshModel("cooldown-none"), cooled = FreshModel("cooldown-4");
  const std::string args = kData + " --log-every 1 --validate-every 1000 --mirror off --steps 8 ";
  Result r = Silk(args + "-o " + plain, "cooldown-none");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = Silk(args + "--lr-cooldown 4 -o " + cooled, "cooldown-4");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const CsvTable a = Log(plain), b = Log(cooled);
  ASSERT_EQ(LoggedSteps(b), LoggedSteps(a));
  ASSERT_EQ(b.rows.size(), 8u);
  const int lr = a.ColumnIndex("lr"), loss = a.ColumnIndex("loss");
  for (size_t i = 0; i < 8; ++i) {
    // Steps 1-4 as without it; steps 5..8 at 4/4, 3/4, 2/4, 1/4 of the Noam rate (the log keeps
    // 7 significant digits).
    const double factor = i < 4 ? 1.0 : (8.0 - static_cast<double>(i)) / 4.0;
    EXPECT_NEAR(b.rows[i][lr], factor * a.rows[i][lr], 1e-6 * a.rows[i][lr]) << "step " << i + 1;
  }
  // A step's loss comes before its update: updates 1-5 are the same (full rate), so the losses
  // of steps 1-6 are; update 6 is at 3/4 of the rate, so step 7's loss differs.
  for (size_t i = 0; i < 6; ++i) EXPECT_EQ(b.rows[i][loss], a.rows[i][loss]) << "step " << i + 1;
  EXPECT_NE(b.rows[6][loss], a.rows[6][loss]);
  const ModelFile with = LoadModelFile(cooled), without = LoadModelFile(plain);
  EXPECT_EQ(with.meta.training_options.at("lr_cooldown"), 4);
  EXPECT_FALSE(without.meta.training_options.contains("lr_cooldown"));
  const std::string name = "layers.0.f1.weight";
  ASSERT_TRUE(with.tensors.count(name)) << name;
  EXPECT_NE(with.tensors.at(name).data, without.tensors.at(name).data);

  const std::string bad = FreshModel("cooldown-bad");
  r = Silk(args + "--lr-cooldown 9 -o " + bad, "cooldown-bad");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(LineCount(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("--lr-cooldown must be 0..--steps (8), not 9"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(bad));
}

// --dropout (docs/training.md, "Dropout"): recorded in the model file and the resume file, kept
// on resume (a resumed run repeats the masks: bit for bit the uninterrupted run), changeable
// with a line on stderr, and it changes the training from the first step's loss on.
TEST(CliTrain, DropoutIsRecordedKeptOnResumeAndChangesTheTraining) {
  const std::string plain = FreshModel("dropout-none"), whole = FreshModel("dropout-whole"),
                    resumed = FreshModel("dropout-resumed");
  const std::string args = kData + " --log-every 1 --validate-every 4 --checkpoint-every 4 ";
  Result r = Silk(args + "--steps 8 -o " + plain, "dropout-none");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = Silk(args + "--steps 8 --dropout 0.2 -o " + whole, "dropout-whole");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = Silk(args + "--steps 4 --dropout 0.2 -o " + resumed, "dropout-resumed-1");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = Silk(args + "--steps 8 --resume -o " + resumed, "dropout-resumed-2");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err.find("trained with dropout"), std::string::npos) << r.err;

  const ModelFile a = LoadModelFile(plain), b = LoadModelFile(whole), c = LoadModelFile(resumed);
  EXPECT_FALSE(a.meta.training_options.contains("dropout"));
  EXPECT_EQ(b.meta.training_options.at("dropout"), 0.2);
  EXPECT_EQ(c.meta.training_options.at("dropout"), 0.2);
  EXPECT_EQ(LoadResumeFile(plain + ".resume").state.at("dropout"), 0.0);
  EXPECT_EQ(LoadResumeFile(resumed + ".resume").state.at("dropout"), 0.2);
  ExpectSameTensors(b.tensors, c.tensors);
  const CsvTable without = Log(plain), with = Log(whole), again = Log(resumed);
  const int loss = without.ColumnIndex("loss");
  ASSERT_EQ(with.rows.size(), 8u);
  ASSERT_EQ(again.rows.size(), 8u);
  EXPECT_NE(with.rows[0][loss], without.rows[0][loss]);  // the same weights, dropped outputs
  for (size_t i = 0; i < 8; ++i) EXPECT_EQ(again.rows[i][loss], with.rows[i][loss]) << i + 1;
  const std::string name = "layers.0.f1.weight";
  ASSERT_TRUE(a.tensors.count(name)) << name;
  EXPECT_NE(a.tensors.at(name).data, b.tensors.at(name).data);

  r = Silk(args + "--steps 9 --resume --dropout 0 -o " + resumed, "dropout-resumed-3");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("the checkpoint trained with dropout 0.2; going on with --dropout 0"),
            std::string::npos)
      << r.err;
  EXPECT_EQ(LoadResumeFile(resumed + ".resume").state.at("dropout"), 0.0);
  EXPECT_FALSE(LoadModelFile(resumed).meta.training_options.contains("dropout"));

  const std::string bad = FreshModel("dropout-bad");
  r = Silk(args + "--steps 1 --dropout 1 -o " + bad, "dropout-bad");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(LineCount(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("--dropout is a probability: 0 <= p < 1, not 1"), std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(bad));
}

TEST(CliTrain, DamagedResumeStateFailsWithOneLineNamingTheFileAndTheKey) {
  const std::string model = FreshModel("damaged-state");
  const std::string args = kData + " --log-every 1 --validate-every 1000 --mirror off ";
  Result r = Silk(args + "--steps 2 -o " + model, "damaged-state");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const ResumeFile good = LoadResumeFile(model + ".resume");
  const std::string reason = " (a damaged resume file)";
  const std::vector<std::pair<std::function<void(nlohmann::json&)>, std::string>> cases = {
      {[](nlohmann::json& s) { s["gap_draw"] = "short"; },
       "gap_draw \"short\" is not \"uniform\" or \"inverse\""},
      {[](nlohmann::json& s) { s["gap_draw"] = 2; },
       "gap_draw 2 is not \"uniform\" or \"inverse\""},
      {[](nlohmann::json& s) { s["sampler_epoch"] = "x"; },
       "sampler_epoch \"x\" is not a non-negative integer"},
      {[](nlohmann::json& s) { s["mirror"] = "yes"; }, "mirror \"yes\" is not true or false"},
      {[](nlohmann::json& s) { s["dropout"] = 1.5; }, "dropout 1.5 is not a probability in [0, 1)"},
      {[](nlohmann::json& s) { s.erase("config"); }, "config is missing"},
      {[](nlohmann::json& s) { s["rng"] = "garbage"; }, "rng is not a generator state"}};
  for (const auto& [damage, message] : cases) {
    ResumeFile damaged = good;
    damage(damaged.state);
    SaveResumeFile(model + ".resume", damaged);
    const std::string bytes = ReadWholeFile(model + ".resume");
    r = Silk(args + "--steps 4 --resume -o " + model, "damaged-state-resume");
    EXPECT_NE(r.exit_code, 0) << message;
    EXPECT_EQ(LineCount(r.err), 1) << r.err;
    EXPECT_NE(r.err.find(model + ".resume: " + message + reason), std::string::npos) << r.err;
    EXPECT_EQ(ReadWholeFile(model + ".resume"), bytes) << message;  // left as it was
    EXPECT_EQ(LoadModelFile(model).meta.training_step, 2) << message;
  }
  // The good state resumes.
  SaveResumeFile(model + ".resume", good);
  r = Silk(args + "--steps 3 --resume -o " + model, "damaged-state-good");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(LoadModelFile(model).meta.training_step, 3);
}

// Non-zero exit, exactly one line on stderr mentioning `names`, no model or resume file.
void ExpectCleanFailure(const std::string& data, const std::vector<std::string>& names,
                        const std::string& name) {
  const std::string model = FreshModel(name);
  const Result r =
      Silk("train --data " + data + " --preset tiny --batch 4 --steps 5 -o " + model, name);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(LineCount(r.err), 1) << r.err;
  for (const std::string& n : names) EXPECT_NE(r.err.find(n), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(model));
  EXPECT_FALSE(fs::exists(model + ".resume"));
}

TEST(CliTrain, BadDataFailsWithOneLineNamingTheFile) {
  const std::string empty = kTmp + "empty-folder";
  fs::remove_all(empty);
  fs::create_directories(empty);
  ExpectCleanFailure(empty, {empty}, "bad-empty");

  // A file of another rig is retargeted onto the first file's skeleton (the next test); one that
  // is not a humanoid cannot be, and is named.
  const std::string mixed = kTmp + "mixed-folder";
  fs::remove_all(mixed);
  fs::create_directories(mixed);
  fs::copy_file(kWalk, mixed + "/a_walk4_subject1.bvh");
  {
    std::string prop =
        "HIERARCHY\nROOT Base\n{\n\tOFFSET 0 0 0\n\tCHANNELS 6 Xposition Yposition Zposition "
        "Zrotation Xrotation Yrotation\n\tJOINT Pole\n\t{\n\t\tOFFSET 0 10 0\n\t\tCHANNELS 3 "
        "Zrotation Xrotation Yrotation\n\t\tEnd Site\n\t\t{\n\t\t\tOFFSET 0 10 0\n\t\t}\n\t}\n}\n"
        "MOTION\nFrames: 80\nFrame Time: 0.0333333\n";
    for (int f = 0; f < 80; ++f) prop += "0 0 0 0 0 0 0 0 0\n";
    std::ofstream(mixed + "/b_prop.bvh", std::ios::binary) << prop;
  }
  ExpectCleanFailure(mixed, {"b_prop.bvh", "humanoid"}, "bad-mixed");

  const std::string corrupt = kTmp + "corrupt-folder";
  fs::remove_all(corrupt);
  fs::create_directories(corrupt);
  fs::copy_file(kWalk, corrupt + "/a_walk4_subject1.bvh");
  fs::copy_file(kDance, corrupt + "/c_dance1_subject1.bvh");
  {
    const std::string bytes = ReadWholeFile(kPush);
    std::ofstream(corrupt + "/b_truncated.bvh", std::ios::binary)
        << bytes.substr(0, bytes.size() / 2);
  }
  ExpectCleanFailure(corrupt, {"b_truncated.bvh"}, "bad-corrupt");
}

TEST(CliTrain, FilesOfAnotherRigAreRetargetedOntoTheFirstFilesSkeleton) {
  const std::string model = FreshModel("other-rig");
  const Result r = Silk("train --data " + kWalk + " " + kBandai +
                            " --preset tiny --batch 4 --steps 2 -o " + model,
                        "other-rig");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("2 files"), std::string::npos) << r.err;
  const nlohmann::json joints = LoadModelFile(model).meta.skeleton.at("joints");
  ASSERT_EQ(joints.size(), 22u);
  EXPECT_EQ(joints[0].at("name"), "Hips");  // LaFAN1's, the first file's
  EXPECT_EQ(joints[1].at("name"), "LeftUpLeg");
}

TEST(CliTrain, AFineTuneRetargetsFilesOfAnotherRigOntoTheModelsSkeleton) {
  const std::string base = FreshModel("other-rig-base");
  Result r = Silk("train --data " + kWalk + " " + kDance +
                      " --preset tiny --batch 4 --steps 2 -o " + base,
                  "other-rig-base");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string tuned = FreshModel("other-rig-tuned");
  r = Silk("train --data " + kBandai + " --init-from " + base +
               " --batch 4 --steps 3 --validation-takes walk4_subject1 -o " + tuned,
           "other-rig-tuned");
  // The Bandai clip alone is the training take; walk4_subject1 is not among the files.
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("walk4_subject1"), std::string::npos) << r.err;
  r = Silk("train --data " + kBandai + " " + kBandai2 + " --init-from " + base +
               " --batch 4 --steps 3 --validation-takes dataset-1_walk_normal_001 -o " + tuned,
           "other-rig-tuned");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json joints = LoadModelFile(tuned).meta.skeleton.at("joints");
  ASSERT_EQ(joints.size(), 22u);
  EXPECT_EQ(joints[0].at("name"), "Hips");  // the model's, not Bandai Namco's joint_Root
  EXPECT_EQ(LoadModelFile(tuned).meta.training_step, 3);
}

TEST(CliTrain, BadIntervalsFailWithOneLine) {
  for (const char* option : {"--log-every", "--validate-every", "--checkpoint-every", "--warmup"}) {
    const std::string model = FreshModel("bad-interval");
    const Result r = Silk("train --data " + kWalk + " " + kDance + " --preset tiny --steps 5 " +
                              option + " 0 -o " + model,
                          "bad-interval");
    EXPECT_NE(r.exit_code, 0) << option;
    EXPECT_EQ(LineCount(r.err), 1) << r.err;
    EXPECT_NE(r.err.find(std::string(option) + " must be at least 1"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(model)) << option;
  }
}

TEST(CliTrain, ExistingCheckpointIsNotOverwrittenWithoutResume) {
  const std::string model = FreshModel("no-overwrite");
  const std::string args = kData + " --steps 3 --log-every 1 --validate-every 1000 -o " + model;
  Result r = Silk(args, "no-overwrite-1");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string resume_bytes = ReadWholeFile(model + ".resume");
  const std::string model_bytes = ReadWholeFile(model);
  const std::string log_bytes = ReadWholeFile(model + ".log.csv");
  r = Silk(args, "no-overwrite-2");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(LineCount(r.err), 1) << r.err;
  EXPECT_NE(r.err.find(model + ".resume exists"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--resume"), std::string::npos) << r.err;
  EXPECT_EQ(ReadWholeFile(model + ".resume"), resume_bytes);
  EXPECT_EQ(ReadWholeFile(model), model_bytes);
  EXPECT_EQ(ReadWholeFile(model + ".log.csv"), log_bytes);

  // --resume with other model sizes is refused, naming the checkpoint; nothing is touched.
  r = Silk(args + " --resume --layers 3", "no-overwrite-3");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(LineCount(r.err), 1) << r.err;
  EXPECT_NE(r.err.find(model + ".resume is for a model of other sizes"), std::string::npos)
      << r.err;
  EXPECT_EQ(ReadWholeFile(model + ".resume"), resume_bytes);
  EXPECT_EQ(ReadWholeFile(model), model_bytes);
  EXPECT_EQ(ReadWholeFile(model + ".log.csv"), log_bytes);

  // --resume without a checkpoint is refused.
  const std::string other = FreshModel("no-checkpoint");
  r = Silk(kData + " --steps 3 --resume -o " + other, "no-checkpoint");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(LineCount(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("no checkpoint " + other + ".resume"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(other));
}

TEST(CliTrain, SameSeedSameWeightsOtherSeedOtherWeights) {
  const std::string args = kData + " --steps 10 --log-every 5 --validate-every 1000 ";
  const std::string a = FreshModel("seed-a"), b = FreshModel("seed-b"), c = FreshModel("seed-c");
  ASSERT_EQ(Silk(args + "--seed 3 -o " + a, "seed-a").exit_code, 0);
  ASSERT_EQ(Silk(args + "--seed 3 -o " + b, "seed-b").exit_code, 0);
  ASSERT_EQ(Silk(args + "--seed 4 -o " + c, "seed-c").exit_code, 0);
  const ModelFile ma = LoadModelFile(a), mb = LoadModelFile(b), mc = LoadModelFile(c);
  ExpectSameTensors(ma.tensors, mb.tensors);
  int differing = 0;
  for (const auto& [name, tensor] : ma.tensors) differing += !(tensor == mc.tensors.at(name));
  EXPECT_GT(differing, 10);  // every weight tensor; the norm.* statistics are the same data
}

TEST(CliPlot, PngThroughRsvgConvertOrAClearError) {
  fs::create_directories(kTmp);
  const std::string csv = kTmp + "plot.log.csv";
  std::ofstream(csv) << "step,loss,validation_loss,validation_position_error\n"
                        "10,1.0,-1,-1\n20,0.8,0.9,20\n30,0.7,0.9,20\n40,0.6,0.8,18\n";
  const std::string png = kTmp + "plot.png";
  fs::remove(png);
  // Without rsvg-convert on the PATH: one line saying what to do, no file.
  const Result missing = Silk("plot " + csv + " -o " + png, "plot-missing", "PATH=/nonexistent");
  EXPECT_NE(missing.exit_code, 0);
  EXPECT_EQ(LineCount(missing.err), 1) << missing.err;
  EXPECT_NE(missing.err.find("librsvg2-bin"), std::string::npos) << missing.err;
  EXPECT_NE(missing.err.find(".svg"), std::string::npos) << missing.err;
  EXPECT_FALSE(fs::exists(png));
  // An unknown extension is refused.
  const Result pdf = Silk("plot " + csv + " -o " + kTmp + "plot.pdf", "plot-pdf");
  EXPECT_NE(pdf.exit_code, 0);
  EXPECT_NE(pdf.err.find("name the output .svg or .png"), std::string::npos) << pdf.err;
  // With it: a PNG.
  if (std::system("command -v rsvg-convert >/dev/null 2>&1") != 0)
    GTEST_SKIP() << "rsvg-convert (librsvg2-bin) is not installed";
  const Result r = Silk("plot " + csv + " --log-y --title test -o " + png, "plot-png");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string bytes = ReadWholeFile(png);
  EXPECT_EQ(bytes.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  EXPECT_GT(bytes.size(), 5000u);
}

}  // namespace
}  // namespace silk
