// Reliability (docs/reliability.md) in the library, without OpenCL or the CLI: skeletons the
// BVH reader refuses are refused by the feature-stream reader and both writers too, values
// beyond float32 are refused where they enter, outputs that are not regular files, stale
// temporaries, the output lock, one-line messages, model sizes checked against the tensors,
// zero-element tensors (a UBSan check: run it in the sanitizer build), invalid UTF-8 names.

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>
#include <string>

#include "dataio/bvh.h"
#include "dataio/feature_stream.h"
#include "lib/model/model_file.h"
#include "lib/model/model_io.h"
#include "lib/util/atomic_file.h"
#include "lib/util/error.h"
#include "tests/test_util.h"

namespace silk {
namespace {

namespace fs = std::filesystem;

using test::ErrorOf;

fs::path FreshDir(const std::string& name) {
  return test::FreshTestDir("unit_reliability_" + name);
}

FeatureStreamHeader TwoJointHeader() {
  FeatureStreamHeader h;
  Joint root;
  root.name = "Hips";
  root.channels = {{false, 0}, {false, 1}, {false, 2}, {true, 2}, {true, 1}, {true, 0}};
  Joint leg;
  leg.name = "Leg";
  leg.parent = 0;
  leg.offset = Eigen::Vector3d(0, -40, 0);
  leg.channels = {{true, 2}, {true, 1}, {true, 0}};
  leg.end_site = Eigen::Vector3d(0, -40, 0);
  h.skeleton.joints = {root, leg};
  h.rig.pelvis = 0;
  return h;
}

// The header JSON of a stream with the skeleton edited, written without the writer's checks
// (as another tool or a damaged file could), and read back.
std::string ReadEditedHeader(const std::function<void(nlohmann::json&)>& edit) {
  nlohmann::json j = nlohmann::json::parse(FeatureStreamHeaderJson(TwoJointHeader()));
  edit(j);
  return ErrorOf([&] { FeatureStreamHeaderOfJson(j.dump(), "edited.feat"); });
}

TEST(SkeletonRules, StreamReaderRefusesWhatTheBvhReaderRefuses) {
  using nlohmann::json;
  auto name = [](const char* n) {
    return [n](json& j) { j["skeleton"]["joints"][1]["name"] = n; };
  };
  EXPECT_NE(ReadEditedHeader(name("Hips")).find("joint 1 'Hips': the name is used twice"),
            std::string::npos);
  EXPECT_NE(ReadEditedHeader(name("")).find("joint 1 '': the name is empty"), std::string::npos);
  const std::string newline = ReadEditedHeader(name("Le\ng"));
  EXPECT_NE(newline.find("joint 1 'Le\\ng': the name contains a newline"), std::string::npos)
      << newline;
  EXPECT_EQ(newline.find('\n'), std::string::npos);
  EXPECT_NE(ReadEditedHeader(name("Leg {")).find("ends in '{'"), std::string::npos);
  EXPECT_NE(ReadEditedHeader(name(" Leg")).find("whitespace"), std::string::npos);
  EXPECT_NE(ReadEditedHeader([](json& j) {
              j["skeleton"]["joints"][1]["channels"] = {"Xrotation", "Yrotation", "Zrotation",
                                                        "Xposition", "Yposition", "Zposition",
                                                        "Xrotation"};
            }).find("has 7 channels (at most 6)"),
            std::string::npos);
  EXPECT_NE(ReadEditedHeader([](json& j) {
              j["skeleton"]["joints"][1]["channels"] = {"Xrotation", "Xrotation"};
            }).find("lists a channel twice"),
            std::string::npos);
  EXPECT_NE(ReadEditedHeader([](json& j) {
              j["skeleton"]["joints"][1]["offset"] = {1e39, 0, 0};
            }).find("beyond float32"),
            std::string::npos);
  EXPECT_EQ(ReadEditedHeader([](json&) {}), "(no error)");
}

// A chain of `joints` joints, each the child of the one before.
FeatureStreamHeader ChainHeader(int joints) {
  FeatureStreamHeader h;
  for (int j = 0; j < joints; ++j) {
    Joint joint;
    joint.name = "j" + std::to_string(j);
    joint.parent = j - 1;
    joint.offset = Eigen::Vector3d(0, 1, 0);
    joint.channels = {{true, 0}};
    h.skeleton.joints.push_back(joint);
  }
  h.rig.pelvis = 0;
  return h;
}

TEST(SkeletonRules, DeepChainsAreRefusedByStreamReaderAndBothWriters) {
  // 513 levels (depth 512) is the BVH reader's limit and is fine everywhere.
  EXPECT_NO_THROW(ValidateSkeleton(ChainHeader(kMaxSkeletonDepth + 1).skeleton, "chain"));
  const FeatureStreamHeader deep = ChainHeader(100000);
  Motion motion;
  motion.skeleton = deep.skeleton;
  motion.frame_count = 1;
  motion.values.assign(deep.skeleton.channel_count(), 0.0);
  // Before the fix: a stack overflow (SIGSEGV) in the recursive writer.
  EXPECT_NE(ErrorOf([&] {
              FormatBvh(motion);
            }).find("BVH writer: joint 513 'j513': the hierarchy is deeper than 512 joints"),
            std::string::npos);
  std::ostringstream out;
  EXPECT_NE(ErrorOf([&] { FeatureStreamWriter writer(out, deep); }).find("deeper than 512"),
            std::string::npos);
  // The reader: the header of such a stream, as another tool could write it.
  nlohmann::json j = nlohmann::json::parse(FeatureStreamHeaderJson(ChainHeader(600)));
  EXPECT_NE(ErrorOf([&] { FeatureStreamHeaderOfJson(j.dump(), "deep.feat"); })
                .find("deep.feat: feature stream header: joint 513 'j513': the hierarchy is "
                      "deeper than 512 joints"),
            std::string::npos);
}

TEST(Float32Range, BvhReaderAndBothWritersRefuseValuesBeyondIt) {
  const std::string bvh =
      "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n}\nMOTION\nFrames: 1\n"
      "Frame Time: 0.1\nVALUE\n";
  auto parse = [&](const std::string& value) {
    std::string text = bvh;
    text.replace(text.find("VALUE"), 5, value);
    return ErrorOf([&] { ParseBvh(text, "big.bvh"); });
  };
  EXPECT_EQ(parse("3.4028234e38"), "(no error)");  // FLT_MAX rounded up still fits
  EXPECT_EQ(parse("1e39"),
            "big.bvh:10: motion value '1e39' is beyond the float32 range (|v| > 3.4e38)");
  EXPECT_EQ(parse("-1e300"),
            "big.bvh:10: motion value '-1e300' is beyond the float32 range (|v| > 3.4e38)");
  EXPECT_NE(ErrorOf([&] {
              std::string text = bvh;
              text.replace(text.find("OFFSET 0 0 0"), 12, "OFFSET 0 1e39 0");
              ParseBvh(text, "big.bvh");
            }).find("big.bvh:4: OFFSET value '1e39' is beyond the float32 range"),
            std::string::npos);
  // The stream writer: float32 would store inf, which its reader refuses.
  std::ostringstream out;
  FeatureStreamWriter writer(out, TwoJointHeader());
  std::vector<double> pose(PoseSize(2), 0.0);
  pose[7] = 3e38;
  EXPECT_NO_THROW(writer.WriteFrame(pose.data()));
  pose[7] = 4e38;
  EXPECT_EQ(ErrorOf([&] { writer.WriteFrame(pose.data()); }),
            "feature stream frame 1 value 7 (" + std::to_string(4e38) +
                ") is not finite or beyond float32");
  Motion motion = ParseBvh(
      "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n}\nMOTION\nFrames: 1\n"
      "Frame Time: 0.1\n0\n",
      "a.bvh");
  motion.values[0] = 1e39;
  EXPECT_EQ(ErrorOf([&] { FormatBvh(motion); }),
            "BVH writer: frame 0 channel 0 is not finite or beyond float32");
}

TEST(Messages, PrintableKeepsOneLineAndValidUtf8) {
  EXPECT_EQ(Printable("a\nb\r\tc\x01\x7f"), "a\\nb\\r\\tc\\x01\\x7F");
  EXPECT_EQ(Printable("caf\xC3\xA9 \xE2\x82\xAC"), "caf\xC3\xA9 \xE2\x82\xAC");  // é €
  EXPECT_EQ(Printable("L\xFFLeg \xC3"), "L\\xFFLeg \\xC3");
  EXPECT_EQ(Printable("\xED\xA0\x80"), "\\xED\\xA0\\x80");  // a UTF-16 surrogate
  EXPECT_EQ(Printable("\xC0\xAF"), "\\xC0\\xAF");           // overlong '/'
  EXPECT_TRUE(IsValidUtf8("\xF0\x9F\x99\x82"));
  EXPECT_FALSE(IsValidUtf8("\xF4\x90\x80\x80"));  // above U+10FFFF
}

TEST(Messages, InvalidUtf8NameNamesTheFileAndTheJoint) {
  Motion motion = ParseBvh(
      "HIERARCHY\nROOT L\xFFHips\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n}\nMOTION\nFrames: 1\n"
      "Frame Time: 0.1\n0\n",
      "latin1.bvh");  // the BVH reader takes any bytes
  EXPECT_EQ(ErrorOf([&] { CheckUtf8Names(motion.skeleton, "latin1.bvh"); }),
            "latin1.bvh: joint 0 name 'L\\xFFHips' is not valid UTF-8 (feature streams and model "
            "files store names as UTF-8)");
  FeatureStreamHeader header;
  header.skeleton = motion.skeleton;
  EXPECT_NE(ErrorOf([&] {
              FeatureStreamHeaderJson(header);
            }).find("feature stream header: joint 0 name 'L\\xFFHips' is not valid UTF-8"),
            std::string::npos);
}

TEST(AtomicWrite, SymlinkStaysASymlinkAndItsTargetIsReplaced) {
  const fs::path dir = FreshDir("symlink");
  WriteFileAtomically((dir / "target.txt").string(), "old");
  fs::create_symlink("target.txt", dir / "link.txt");
  WriteFileAtomically((dir / "link.txt").string(), "new");
  EXPECT_TRUE(fs::is_symlink(dir / "link.txt"));
  EXPECT_EQ(ReadWholeFile((dir / "target.txt").string()), "new");
  // A dangling link: its target is created.
  fs::create_symlink("sub/../created.txt", dir / "dangling.txt");
  fs::create_directories(dir / "sub");
  WriteFileAtomically((dir / "dangling.txt").string(), "made");
  EXPECT_TRUE(fs::is_symlink(dir / "dangling.txt"));
  EXPECT_EQ(ReadWholeFile((dir / "created.txt").string()), "made");
  fs::create_symlink("loop2", dir / "loop1");
  fs::create_symlink("loop1", dir / "loop2");
  EXPECT_NE(ErrorOf([&] {
              WriteFileAtomically((dir / "loop1").string(), "x");
            }).find("too many levels of symbolic links"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { WriteFileAtomically(dir.string(), "x"); }).find("it is a directory"),
            std::string::npos);
  for (const auto& entry : fs::directory_iterator(dir))
    EXPECT_NE(entry.path().extension(), ".tmp") << entry.path();
}

TEST(AtomicWrite, FifoIsWrittenInPlace) {
  const fs::path dir = FreshDir("fifo");
  const fs::path fifo = dir / "out.fifo";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0644), 0);
  const pid_t reader = ::fork();
  if (reader == 0) {  // the child copies the FIFO to a file
    const std::string bytes = ReadWholeFile(fifo.string());
    WriteFileAtomically((dir / "received").string(), bytes);
    ::_exit(0);
  }
  // Through a symlink to the FIFO (as /dev/stdout leads to a pipe): in place as well.
  fs::create_symlink("out.fifo", dir / "link");
  WriteFileAtomically((dir / "link").string(), "through the pipe");
  int status = 0;
  ::waitpid(reader, &status, 0);
  EXPECT_TRUE(fs::is_symlink(dir / "link"));
  struct stat st;
  ASSERT_EQ(::lstat(fifo.c_str(), &st), 0);
  EXPECT_TRUE(S_ISFIFO(st.st_mode));
  EXPECT_EQ(ReadWholeFile((dir / "received").string()), "through the pipe");
}

// A signal prints one "interrupted" line, unless the command already printed its error line
// (QuietInterruptions): then it only exits 128 + the signal. Under mpirun, the rank that printed
// the error can get mpirun's SIGTERM while it exits.
TEST(Interruption, SignalPrintsOneLineUnlessTheErrorWasAlreadyPrinted) {
  const fs::path dir = FreshDir("interrupted");
  for (const bool quiet : {false, true}) {
    const fs::path err = dir / (quiet ? "quiet.err" : "loud.err");
    const pid_t child = ::fork();
    if (child == 0) {
      std::FILE* f = std::freopen(err.c_str(), "w", stderr);
      (void)f;
      InstallTemporaryCleanup("silk test");
      if (quiet) QuietInterruptions();
      ::raise(SIGTERM);
      ::_exit(0);  // not reached
    }
    int status = 0;
    ASSERT_EQ(::waitpid(child, &status, 0), child);
    ASSERT_TRUE(WIFEXITED(status));
    EXPECT_EQ(WEXITSTATUS(status), 128 + SIGTERM);
    EXPECT_EQ(ReadWholeFile(err.string()),
              quiet ? ""
                    : "silk test: error: interrupted by SIGTERM before finishing; "
                      "temporary files removed\n");
  }
}

TEST(AtomicWrite, CharacterDeviceIsWrittenInPlaceAndEnospcReported) {
  const fs::path dir = FreshDir("device");
  const fs::path full = dir / "full", null = dir / "null";
  if (::mknod(full.c_str(), S_IFCHR | 0666, makedev(1, 7)) != 0 ||
      ::mknod(null.c_str(), S_IFCHR | 0666, makedev(1, 3)) != 0) {
    GTEST_SKIP() << "mknod needs root (CAP_MKNOD)";
  }
  EXPECT_NO_THROW(WriteFileAtomically(null.string(), "discarded"));
  EXPECT_EQ(ErrorOf([&] { WriteFileAtomically(full.string(), "no room"); }),
            "cannot write " + full.string() + ": No space left on device");
  struct stat st;
  ASSERT_EQ(::stat(full.c_str(), &st), 0);
  EXPECT_TRUE(S_ISCHR(st.st_mode));
  ASSERT_EQ(::stat(null.c_str(), &st), 0);
  EXPECT_TRUE(S_ISCHR(st.st_mode));
}

// The pid of a process that has exited (and been reaped).
pid_t DeadPid() {
  const pid_t child = ::fork();
  if (child == 0) ::_exit(0);
  int status = 0;
  ::waitpid(child, &status, 0);
  return child;
}

TEST(AtomicWrite, StaleTemporariesOfDeadProcessesAreSwept) {
  const fs::path dir = FreshDir("sweep");
  const std::string dead = std::to_string(DeadPid());
  const std::string alive = std::to_string(::getpid());
  for (const std::string& name : std::vector<std::string>{
           "m.safetensors.resume." + dead + ".a1B2c3.tmp", "m.safetensors." + dead + ".zzzzzz.tmp",
           "m.safetensors.resume." + alive + ".a1B2c3.tmp", "other." + dead + ".short.tmp",
           "m.safetensors.resume.XXXXXX.tmp", "notes.txt"}) {
    std::ofstream(dir / name) << "x";
  }
  EXPECT_EQ(SweepStaleTemporaries(dir.string(), "m.safetensors.resume"), 1);
  EXPECT_FALSE(fs::exists(dir / ("m.safetensors.resume." + dead + ".a1B2c3.tmp")));
  EXPECT_TRUE(fs::exists(dir / ("m.safetensors." + dead + ".zzzzzz.tmp")));
  // Writing a file sweeps its own stale temporaries.
  WriteFileAtomically((dir / "m.safetensors").string(), "model");
  EXPECT_FALSE(fs::exists(dir / ("m.safetensors." + dead + ".zzzzzz.tmp")));
  // Kept: a live process's, other names, the old naming without a pid.
  EXPECT_TRUE(fs::exists(dir / ("m.safetensors.resume." + alive + ".a1B2c3.tmp")));
  EXPECT_TRUE(fs::exists(dir / ("other." + dead + ".short.tmp")));
  EXPECT_TRUE(fs::exists(dir / "m.safetensors.resume.XXXXXX.tmp"));
  EXPECT_TRUE(fs::exists(dir / "notes.txt"));
}

TEST(OutputLock, SecondHolderIsRefusedUntilTheFirstReleases) {
  const fs::path dir = FreshDir("lock");
  const std::string model = (dir / "m.safetensors").string();
  {
    const OutputLock first(model);
    EXPECT_TRUE(fs::exists(model + ".lock"));
    // Another process (flock is per open file, so a child process shows it).
    const pid_t child = ::fork();
    if (child == 0) {
      try {
        OutputLock second(model);
      } catch (const Error& e) {
        ::_exit(std::string(e.what()).find("is being written by another process") !=
                        std::string::npos
                    ? 3
                    : 4);
      }
      ::_exit(0);
    }
    int status = 0;
    ::waitpid(child, &status, 0);
    EXPECT_EQ(WEXITSTATUS(status), 3);
  }
  EXPECT_FALSE(fs::exists(model + ".lock"));
  EXPECT_NO_THROW(OutputLock again(model));
}

TEST(ModelFile, ZeroElementTensorsRoundTripWithoutNullPointers) {  // run under UBSan
  const fs::path dir = FreshDir("empty_tensor");
  TensorFile file;
  file.format = "silk-test";
  file.tensors["empty"] = HostTensor({0, 4}, {});
  file.tensors["also_empty"] = HostTensor({3, 0}, {});
  const std::string path = (dir / "empty.safetensors").string();
  SaveTensorFile(path, file);
  const TensorFile back = LoadTensorFile(path, "silk-test", 1);
  EXPECT_TRUE(back.tensors.at("empty") == file.tensors.at("empty"));
  EXPECT_TRUE(back.tensors.at("also_empty") == file.tensors.at("also_empty"));
  EXPECT_FALSE(back.tensors.at("empty") == file.tensors.at("also_empty"));
  EXPECT_EQ(back.tensors.at("empty").shape, (std::vector<int64_t>{0, 4}));
}

TEST(ModelFile, SizesAreCheckedAgainstTheTensorsBeforeAllocating) {
  ModelConfig config = ModelConfig::Preset("tiny", 5, 3);
  std::map<std::string, HostTensor> tensors;
  auto add = [&](const std::string& name, std::vector<int64_t> shape) {
    HostTensor t;
    t.shape = shape;
    t.data.assign(t.element_count(), 0.0f);
    tensors[name] = t;
  };
  add("inp.weight", {64, 5});
  add("out.weight", {3, 64});
  for (int l = 0; l < 2; ++l) {
    add("layers." + std::to_string(l) + ".f1.weight", {256, 64});
    add("layers." + std::to_string(l) + ".o.weight", {64, 64});
  }
  EXPECT_NO_THROW(CheckWeightsFit(config, tensors, "m"));
  config.layers = 1000000;
  EXPECT_EQ(
      ErrorOf([&] { CheckWeightsFit(config, tensors, "m"); }),
      "m: metadata 'layers' = 1000000 does not match the layers whose weights the file holds");
  config.layers = 1;
  EXPECT_NE(ErrorOf([&] { CheckWeightsFit(config, tensors, "m"); }).find("'layers' = 1 "),
            std::string::npos);
  config.layers = 2;
  config.d_ff = 1 << 20;
  EXPECT_EQ(ErrorOf([&] { CheckWeightsFit(config, tensors, "m"); }),
            "m: tensor 'layers.0.f1.weight' does not have the shape [1048576, 64] that the "
            "metadata's sizes give");
}

}  // namespace
}  // namespace silk
