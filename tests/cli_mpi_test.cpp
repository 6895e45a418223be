// mpirun -np 2 silk train (docs/training.md, "Several devices"): two ranks of half the batch
// train the same weights and loss curve as one process of the whole batch, bit for bit (also
// three ranks, and shard trees that span ranks), resume works from a
// checkpoint of either rank count, a SIGINT on one rank stops both with one checkpoint, a rank
// that dies ends the job, bad input gives one error line. Real LaFAN1 takes, the tiny preset.
// Skipped when silk was built without MPI (no libopenmpi-dev).

#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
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

#ifdef SILK_MPIRUN
const std::string kMpirun = SILK_MPIRUN;
#else
const std::string kMpirun;
#endif
const std::string kSilk = test::SilkExecutable();  // $SILK_UNDER_TEST or this build's
const std::string kLafan = std::string(SILK_SHARED_DATA) + "/lafan1/";
const std::string kTmp = std::string(SILK_TEST_TMP) + "/cli_mpi/";
const std::string kCache = kTmp + "shared.cache";
// As root (CI), with more ranks than cores, not bound to cores (the machine is shared).
const std::string kLaunch = kMpirun + " --allow-run-as-root --oversubscribe --bind-to none -np ";

// Two training takes, one validation take, the tiny model, validation every 10 steps (log
// rows: --log-every 5 in Train, 1 in the background runs).
std::string Data() {
  return "train --data " + kLafan + "walk4_subject1.bvh " + kLafan + "dance1_subject1.bvh " +
         kLafan +
         "push1_subject2.bvh --validation-takes push1_subject2 --preset tiny --warmup 20 "
         "--validation-windows 64 --validate-every 10 --seed 3 ";
}

#define SKIP_WITHOUT_MPI() \
  if (kMpirun.empty()) GTEST_SKIP() << "silk was built without MPI (install libopenmpi-dev)"

struct Result {
  int exit_code = -1;
  std::string err;
};

// "silk ARGS" in one process (ranks == 0) or under mpirun -np RANKS, stderr kept.
Result Train(int ranks, const std::string& args, const std::string& name) {
  const std::string stderr_path = kTmp + name + ".stderr";
  const std::string launcher = ranks > 0 ? kLaunch + std::to_string(ranks) + " " : "";
  const std::string command = "timeout 600 " + launcher + kSilk + " " + args + " --log-every 5 2>" +
                              stderr_path + " >/dev/null";
  const int status = std::system(command.c_str());
  Result r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.err = ReadWholeFile(stderr_path);
  return r;
}

std::string FreshModel(const std::string& name) {
  fs::create_directories(kCache);
  const std::string model = kTmp + name + ".safetensors";
  for (const char* suffix : {"", ".resume", ".log.csv", ".cache"}) fs::remove_all(model + suffix);
  fs::create_directory_symlink(kCache, model + ".cache");
  return model;
}

int Count(const std::string& text, const std::string& word) {
  int n = 0;
  for (size_t at = text.find(word); at != std::string::npos; at = text.find(word, at + 1)) ++n;
  return n;
}

// The largest |a - b| / |b| (L2 norms) over the tensors of two model files; `worst` names it.
double WorstRelativeDifference(const std::string& a_path, const std::string& b_path,
                               std::string* worst) {
  const ModelFile a = LoadModelFile(a_path), b = LoadModelFile(b_path);
  EXPECT_EQ(a.tensors.size(), b.tensors.size());
  double largest = 0;
  for (const auto& [name, ta] : a.tensors) {
    const HostTensor& tb = b.tensors.at(name);
    EXPECT_EQ(ta.data.size(), tb.data.size()) << name;
    double diff = 0, norm = 0;
    for (size_t i = 0; i < ta.data.size() && i < tb.data.size(); ++i) {
      diff += (double(ta.data[i]) - tb.data[i]) * (double(ta.data[i]) - tb.data[i]);
      norm += double(tb.data[i]) * tb.data[i];
    }
    const double relative = norm > 0 ? std::sqrt(diff / norm) : std::sqrt(diff);
    if (relative >= largest) {
      largest = relative;
      *worst = name;
    }
  }
  return largest;
}

// The two logs have the same rows, and the same loss, validation loss and position error, lr
// and gradient norm in each, to every printed digit (not samples/s and elapsed seconds).
// Printed.
void ExpectSameLossCurve(const std::string& a_model, const std::string& b_model) {
  const CsvTable a = ReadCsvTable(a_model + ".log.csv"), b = ReadCsvTable(b_model + ".log.csv");
  ASSERT_EQ(a.rows.size(), b.rows.size());
  ASSERT_FALSE(a.rows.empty());
  for (size_t i = 0; i < a.rows.size(); ++i) {
    for (int column = 0; column <= 5; ++column)
      EXPECT_EQ(a.rows[i][column], b.rows[i][column])
          << "step " << a.rows[i][0] << " column " << a.columns[column];
    std::printf("step %3.0f  loss %.6f / %.6f  validation %.6f / %.6f\n", a.rows[i][0],
                a.rows[i][1], b.rows[i][1], a.rows[i][2], b.rows[i][2]);
  }
}

// The last step in the log (-1: no log or no row yet).
double ModelStep(const std::string& model) {
  if (!fs::exists(model + ".log.csv")) return -1;
  try {
    const CsvTable log = ReadCsvTable(model + ".log.csv");
    return log.rows.empty() ? -1 : log.rows.back()[0];
  } catch (const std::exception&) {  // a row being written
    return -1;
  }
}

TEST(CliMpi, TwoRanksOfBatch32EqualOneProcessOfBatch64) {
  SKIP_WITHOUT_MPI();
  const std::string one = FreshModel("one"), two = FreshModel("two");
  const std::string args = Data() + "--steps 50 ";
  Result r = Train(0, args + "--batch 64 -o " + one, "one");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(Count(r.err, "2 gradient shards of 32 windows"), 1) << r.err;
  r = Train(2, args + "--batch 32 -o " + two, "two");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // Rank 0 alone prints; the weights were the same at the checkpoint; the exchange was timed.
  EXPECT_EQ(Count(r.err, "silk train: done: 50 steps"), 1) << r.err;
  EXPECT_EQ(Count(r.err, "2 ranks of batch 32 (64 windows a step); 2 gradient shards of 32"), 1)
      << r.err;
  EXPECT_EQ(Count(r.err, "2 ranks: all-reduce "), 1) << r.err;
  EXPECT_EQ(Count(r.err, "waiting for the slower rank"), 1) << r.err;
  EXPECT_EQ(Count(r.err, "differ"), 0) << r.err;
  std::string worst;
  const double relative = WorstRelativeDifference(two, one, &worst);
  std::printf("worst tensor %s: |two - one| / |one| = %.3g\n", worst.c_str(), relative);
  // The issue asks for 1e-5; the shards make it exact: both runs compute the same two shards
  // of 32 windows and add their gradients once (lib/train/shards.h).
  EXPECT_LE(relative, 1e-5) << worst;
  EXPECT_EQ(relative, 0.0) << worst;
  ExpectSameLossCurve(two, one);
}

// Dropout's masks are drawn from (seed, step) and the rows of the global batch
// (lib/compute/dropout.h), so the ranks' shards drop what one process's shards drop.
TEST(CliMpi, TwoRanksEqualOneProcessWithDropout) {
  SKIP_WITHOUT_MPI();
  const std::string one = FreshModel("one-dropout"), two = FreshModel("two-dropout");
  const std::string args = Data() + "--steps 10 --dropout 0.2 ";
  Result r = Train(0, args + "--batch 64 -o " + one, "one-dropout");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = Train(2, args + "--batch 32 -o " + two, "two-dropout");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::string worst;
  EXPECT_EQ(WorstRelativeDifference(two, one, &worst), 0.0) << worst;
  ExpectSameLossCurve(two, one);
}

TEST(CliMpi, ResumeWithTwoRanksFromOneAndWithOneFromTwo) {
  SKIP_WITHOUT_MPI();
  const std::string whole = FreshModel("whole"), up = FreshModel("up"), down = FreshModel("down");
  // Shards of 8 windows: 1 x 16 and 2 x 8 are the same run (one process sums two shards).
  const std::string args = Data() + "--shard 8 --batch 16 ";
  const std::string half = Data() + "--shard 8 --batch 8 ";
  Result r = Train(0, args + "--steps 20 -o " + whole, "whole");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // 1 rank of 16, then 2 ranks of 8.
  ASSERT_EQ(Train(0, args + "--steps 10 -o " + up, "up-1").exit_code, 0);
  r = Train(2, half + "--steps 20 --resume -o " + up, "up-2");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(Count(r.err, "resuming"), 1) << r.err;
  // 2 ranks of 8, then 1 rank of 16.
  ASSERT_EQ(Train(2, half + "--steps 10 -o " + down, "down-1").exit_code, 0);
  r = Train(0, args + "--steps 20 --resume -o " + down, "down-2");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const std::string& model : {up, down}) {
    std::string worst;
    const double relative = WorstRelativeDifference(model, whole, &worst);
    std::printf("%s: worst tensor %s, relative %.3g\n", model.c_str(), worst.c_str(), relative);
    EXPECT_EQ(relative, 0.0) << model << " " << worst;
    EXPECT_EQ(ModelStep(model), 20);
    ExpectSameLossCurve(model, whole);
  }
}

TEST(CliMpi, ThreeRanksAndShardTreesThatSpanRanks) {
  SKIP_WITHOUT_MPI();
  // 48 windows a step in 6 shards of 8: one process sums all 6 on its device; 2 ranks sum 3
  // each (rank 0 the tree nodes 0-1 and 2, rank 1 nodes 3 and 4-5; rank 0 adds the four); 3
  // ranks 2 each. Not MPI_Allreduce: the same bits for every rank count.
  const std::string one = FreshModel("six-1"), two = FreshModel("six-2"),
                    three = FreshModel("six-3");
  const std::string args = Data() + "--shard 8 --steps 10 ";
  Result r = Train(0, args + "--batch 48 -o " + one, "six-1");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = Train(2, args + "--batch 24 -o " + two, "six-2");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = Train(3, args + "--batch 16 -o " + three, "six-3");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(Count(r.err, "3 ranks of batch 16 (48 windows a step); 6 gradient shards of 8"), 1)
      << r.err;
  for (const std::string& model : {two, three}) {
    std::string worst;
    const double relative = WorstRelativeDifference(model, one, &worst);
    std::printf("%s: worst tensor %s, relative %.3g\n", model.c_str(), worst.c_str(), relative);
    EXPECT_EQ(relative, 0.0) << model << " " << worst;
    ExpectSameLossCurve(model, one);
  }
}

TEST(CliMpi, BadInputGivesOneErrorLine) {
  SKIP_WITHOUT_MPI();
  const std::string model = FreshModel("bad");
  Result r = Train(2, "train --data " + kTmp + "no-such-folder --preset tiny -o " + model, "bad");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(Count(r.err, "silk train: error:"), 1) << r.err;
  EXPECT_EQ(Count(r.err, "no-such-folder"), 1) << r.err;
  EXPECT_FALSE(fs::exists(model));
  // A bad option: every rank parses the command line, rank 0 alone says so.
  r = Train(2, Data() + "--batch many -o " + model, "bad-option");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(Count(r.err, "silk train: error:"), 1) << r.err;
  EXPECT_EQ(Count(r.err, "many"), 1) << r.err;
  // A checkpoint to resume that is not there: the same on every rank, one line.
  r = Train(2, Data() + "--steps 3 --resume -o " + model, "bad-resume");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(Count(r.err, "silk train: error: --resume: no checkpoint"), 1) << r.err;
}

// The pids of mpirun's children (the ranks), by OMPI_COMM_WORLD_RANK.
std::vector<pid_t> Ranks(pid_t mpirun, int count) {
  std::vector<pid_t> ranks(count, -1);
  for (const auto& entry : fs::directory_iterator("/proc")) {
    const std::string name = entry.path().filename();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::ifstream stat(entry.path() / "stat");
    std::string line;
    std::getline(stat, line);
    const size_t close = line.rfind(')');
    if (close == std::string::npos) continue;
    std::istringstream fields(line.substr(close + 2));
    char state;
    pid_t parent = 0;
    fields >> state >> parent;
    if (parent != mpirun) continue;
    std::ifstream environ(entry.path() / "environ");
    std::string variable;
    while (std::getline(environ, variable, '\0')) {
      if (variable.rfind("OMPI_COMM_WORLD_RANK=", 0) == 0) {
        const int rank = std::stoi(variable.substr(21));
        if (rank < count) ranks[rank] = std::stoi(name);
      }
    }
  }
  return ranks;
}

// mpirun -np 2 silk train ... in the background; waits until the log has a row.
pid_t StartTwoRanks(const std::string& model, const std::string& stderr_path) {
  std::vector<std::string> args;
  std::istringstream words(kLaunch + "2 " + kSilk + " " + Data() +
                           "--batch 8 --steps 100000 --log-every 1 -o " + model);
  for (std::string w; words >> w;) args.push_back(w);
  const pid_t pid = fork();
  if (pid == 0) {
    const int err = open(stderr_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    dup2(err, 2);
    dup2(open("/dev/null", O_WRONLY), 1);
    std::vector<char*> argv;
    for (std::string& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    execv(argv[0], argv.data());
    _exit(127);
  }
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(300);
  while (std::chrono::steady_clock::now() < end && ModelStep(model) < 2 && kill(pid, 0) == 0 &&
         waitpid(pid, nullptr, WNOHANG) == 0)
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  return pid;
}

int WaitExitCode(pid_t pid) {
  int status = 0;
  waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

struct Stopped {
  std::string model, err;
  int exit_code = -1;
  double seconds = 0;  // from the signal to mpirun's end
};

// Starts mpirun -np 2 in the background, sends `signal` to rank 1 alone once the log has two
// rows, and waits for mpirun.
Stopped SignalRankOne(const std::string& name, int signal) {
  Stopped s;
  s.model = FreshModel(name);
  const std::string stderr_path = kTmp + name + ".stderr";
  const pid_t mpirun = StartTwoRanks(s.model, stderr_path);
  const std::vector<pid_t> ranks = Ranks(mpirun, 2);
  if (ModelStep(s.model) < 2 || ranks[1] <= 0) {
    ADD_FAILURE() << "no second log row or no rank 1: " << ReadWholeFile(stderr_path);
    kill(mpirun, SIGKILL);
  } else {
    kill(ranks[1], signal);
  }
  const auto start = std::chrono::steady_clock::now();
  s.exit_code = WaitExitCode(mpirun);
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  s.err = ReadWholeFile(stderr_path);
  return s;
}

TEST(CliMpi, SigintOnOneRankStopsBothWithOneCheckpoint) {
  SKIP_WITHOUT_MPI();
  const Stopped s = SignalRankOne("sigint", SIGINT);  // rank 0 stops at the same step
  EXPECT_NE(s.exit_code, 0) << s.err;
  EXPECT_EQ(Count(s.err, "interrupted: checkpoint written at step"), 1) << s.err;
  // The checkpoint is of the step the log ends at, and it resumes with one rank.
  const double stopped = ModelStep(s.model);
  EXPECT_EQ(double(LoadModelFile(s.model).meta.training_step), stopped);
  const int64_t target = static_cast<int64_t>(stopped) + 2;
  const Result r =
      Train(0, Data() + "--batch 16 --steps " + std::to_string(target) + " --resume -o " + s.model,
            "sigint-resume");
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(ModelStep(s.model), target);
}

TEST(CliMpi, RankThatDiesEndsTheJob) {
  SKIP_WITHOUT_MPI();
  const Stopped s = SignalRankOne("dies", SIGKILL);
  const std::string& err = s.err;
  EXPECT_NE(s.exit_code, 0) << err;
  EXPECT_LT(s.seconds, 60) << err;
  EXPECT_NE(err.find("rank 1"), std::string::npos) << err;  // mpirun names the rank
  EXPECT_NE(err.find("signal 9"), std::string::npos) << err;
}

}  // namespace
}  // namespace silk
