// silk eval: the LaFAN1 in-betweening benchmark (docs/benchmark.md) for the zero-velocity and
// interpolation baselines, and (once wired) for trained models.

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cli/command.h"
#include "cli/options.h"
#include "dataio/bvh.h"
#include "dataio/ik.h"
#include "dataio/mirror.h"
#include "lib/eval/lafan1.h"
#include "lib/eval/methods.h"
#include "lib/eval/metrics.h"
#include "lib/eval/other_rig.h"
#include "lib/fill/inbetweener.h"
#include "lib/train/corpus.h"
#include "lib/util/error.h"
#include "lib/util/text.h"
#include "lib/windows/layout.h"

namespace silk::cli {

namespace {

namespace po = boost::program_options;

std::vector<int> ParseLengths(const std::string& text, int max_length) {
  std::vector<int> lengths;
  for (const std::string& part : SplitCommas(text)) {
    size_t used = 0;
    int n = 0;
    try {
      n = std::stoi(part, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (part.empty() || used != part.size() || n < 1 || n > max_length) {
      throw Error("--lengths: '" + part + "' is not a transition length in 1.." +
                  std::to_string(max_length));
    }
    lengths.push_back(n);
  }
  return lengths;
}

// A trained model as a Method: its predictions go through the call of silk fill (FillClips)
// and are reconstructed through analytic IK on the test files' skeleton, as `silk fill` hands
// them to the user.
std::vector<Method> ModelMethods(const std::string& model_path, const Benchmark& benchmark,
                                 const std::string& ik_mode, const std::string& device,
                                 const EvalCondition& condition, bool foot_lock,
                                 const FillMethod& fill_method, bool* averaged,
                                 bool* blended) {
  const Motion first = ReadBvhFile(benchmark.test_files.at(0));
  auto model = std::make_shared<Inbetweener>(model_path, device);
  *averaged = MirrorMapFor(fill_method.mirror_average, first.skeleton, model->rig(),
                           "--mirror-average")
                  .has_value();
  *blended = *blended || (fill_method.interpolation_blend && !model->interpolation_blend().empty());
  std::string name = model_path.substr(model_path.find_last_of('/') + 1);
  const IkMode ik = ParseIkMode(ik_mode);
  std::vector<Method> methods{ModelBenchmarkMethod(model, fill_method, first.skeleton,
                                                   benchmark.stats.skeleton, first.frame_time,
                                                   ik, name, condition)};
  if (foot_lock)
    methods.push_back(ModelBenchmarkMethod(model, fill_method, first.skeleton,
                                           benchmark.stats.skeleton, first.frame_time, ik,
                                           name + " + foot-lock", condition, true));
  return methods;
}

struct MethodScores {
  std::string name;
  std::vector<MetricResult> by_length;
};

void PrintTable(const Benchmark& benchmark, const BenchmarkOptions& options,
                const std::vector<int>& lengths, const std::vector<MethodScores>& scores,
                const std::string& conditions, const std::string& model_output) {
  std::printf(
      "LaFAN1 protocol: %zu test windows (%d frames every %d) from %zu file(s) of subject(s)"
      " %s; L2P statistics from %d windows of subject(s) %s\n\n",
      benchmark.windows.size(), options.test_window, options.test_offset,
      benchmark.test_files.size(), FormatSubjectList(options.test_subjects).c_str(),
      benchmark.stats.window_count, FormatSubjectList(options.train_subjects).c_str());
  if (!conditions.empty()) std::printf("given inside the gap: %s\n\n", conditions.c_str());
  if (!model_output.empty()) std::printf("model output: %s\n\n", model_output.c_str());
  int name_width = 15;
  for (const MethodScores& s : scores)
    name_width = std::max(name_width, static_cast<int>(s.name.size()));
  const int block = static_cast<int>(lengths.size()) * 9;
  std::printf("%-*s", name_width, "");
  std::printf(" | %-*s | %-*s | %-*s | foot skate (cm/frame)", block - 1, "L2Q", block - 1, "L2P",
              block - 1, "NPSS");
  std::printf("\n%-*s", name_width, "length");
  for (int m = 0; m < 4; ++m) {
    std::printf(" |");
    for (int n : lengths) std::printf("%9d", n);
  }
  std::printf("\n");
  for (const MethodScores& s : scores) {
    std::printf("%-*s", name_width, s.name.c_str());
    std::printf(" |");
    for (const MetricResult& r : s.by_length) std::printf("%9.4f", r.l2q);
    std::printf(" |");
    for (const MetricResult& r : s.by_length) std::printf("%9.4f", r.l2p);
    std::printf(" |");
    for (const MetricResult& r : s.by_length) std::printf("%9.5f", r.npss);
    std::printf(" |");
    for (const MetricResult& r : s.by_length) std::printf("%9.4f", r.foot_skate);
    std::printf("\n");
  }
}

void PrintJson(const Benchmark& benchmark, const BenchmarkOptions& options,
               const std::vector<int>& lengths, const std::vector<MethodScores>& scores,
               const EvalCondition& condition, bool end_correction, bool mirror_average,
               bool interpolation_blend) {
  nlohmann::ordered_json out;
  out["protocol"] = "lafan1";
  out["data"] = options.folders;
  out["train_subjects"] = options.train_subjects;
  out["test_subjects"] = options.test_subjects;
  out["train_files"] = benchmark.train_files.size();
  out["test_files"] = benchmark.test_files.size();
  out["stats_windows"] = benchmark.stats.window_count;
  out["test_windows"] = benchmark.windows.size();
  out["test_window"] = options.test_window;
  out["test_offset"] = options.test_offset;
  out["context"] = options.context;
  out["forward_axis"] = FormatForwardAxis(benchmark.forward);
  out["lengths"] = lengths;
  out["keys"] = condition.key_mid ? "mid" : "none";
  out["root"] = condition.root_keep ? "keep" : "none";
  out["end_correction"] = end_correction;
  out["mirror_average"] = mirror_average;
  out["interpolation_blend"] = interpolation_blend;
  std::vector<std::string> feet;
  const Skeleton skeleton = ReadBvhFile(benchmark.test_files.at(0)).skeleton;
  for (int foot : benchmark.feet) feet.push_back(skeleton.joints[foot].name);
  out["feet"] = feet;
  nlohmann::ordered_json methods = nlohmann::ordered_json::array();
  for (const MethodScores& s : scores) {
    nlohmann::ordered_json m;
    m["name"] = s.name;
    std::vector<double> l2q, l2p, npss, skate;
    std::vector<long long> contacts;
    for (const MetricResult& r : s.by_length) {
      l2q.push_back(r.l2q);
      l2p.push_back(r.l2p);
      npss.push_back(r.npss);
      skate.push_back(r.foot_skate);
      contacts.push_back(r.contact_frames);
    }
    m["l2q"] = l2q;
    m["l2p"] = l2p;
    m["npss"] = npss;
    m["foot_skate"] = skate;
    m["contact_frames"] = contacts;
    methods.push_back(m);
  }
  out["methods"] = methods;
  std::cout << out.dump(2) << "\n";
}

// Scores of a model on clips of another rig (lib/eval/other_rig.h), as a table or JSON.
void PrintOtherRig(const OtherRigEval& eval, const OtherRigEvalOptions& options,
                   const std::vector<std::string>& folders, bool json) {
  const std::vector<double>& interp = eval.methods[1].error;
  if (json) {
    nlohmann::ordered_json out;
    out["protocol"] = "other-rig";
    out["data"] = folders;
    out["files"] = eval.files;
    out["windows"] = eval.windows;
    out["window"] = options.window;
    out["offset"] = options.offset;
    out["lengths"] = options.lengths;
    out["mapping"] = eval.mapping;
    nlohmann::ordered_json methods = nlohmann::ordered_json::array();
    for (const OtherRigScores& s : eval.methods) {
      std::vector<double> ratio;
      for (size_t l = 0; l < s.error.size(); ++l) ratio.push_back(s.error[l] / interp[l]);
      methods.push_back({{"name", s.name}, {"joint_error", s.error}, {"ratio_to_interpolation", ratio}});
    }
    out["methods"] = methods;
    std::cout << out.dump(2) << "\n";
    return;
  }
  std::printf(
      "other-rig protocol: %d windows (%d model frames every %d) from %d file(s); mean distance "
      "of every joint of the clips' own rig from the truth over the transition (clip units)\n"
      "%s\n\n",
      eval.windows, options.window, options.offset, eval.files, eval.mapping.c_str());
  int name_width = 15;
  for (const OtherRigScores& s : eval.methods)
    name_width = std::max(name_width, static_cast<int>(s.name.size()));
  const int block = static_cast<int>(options.lengths.size()) * 9;
  std::printf("%-*s | %-*s | ratio to interpolation\n%-*s", name_width, "", block - 1,
              "joint error", name_width, "length");
  for (int m = 0; m < 2; ++m) {
    std::printf(" |");
    for (int n : options.lengths) std::printf("%9d", n);
  }
  std::printf("\n");
  for (const OtherRigScores& s : eval.methods) {
    std::printf("%-*s |", name_width, s.name.c_str());
    for (double e : s.error) std::printf("%9.4f", e);
    std::printf(" |");
    for (size_t l = 0; l < s.error.size(); ++l) std::printf("%9.3f", s.error[l] / interp[l]);
    std::printf("\n");
  }
}

int Run(const Args& args) {
  po::options_description options("Options");
  std::vector<std::string> folders, models;
  std::string train, test, lengths_text, forward_text, ik_mode,
      keys = "none", root = "none", foot_lock = "off";
  options.add_options()(
      "data", po::value(&folders)->multitoken()->composing()->required(),
      "folder(s) with LaFAN1-style BVH files named <theme><take>_subject<N>[_...].bvh (required)")(
      "train", po::value(&train)->default_value("1-4"),
      "subjects whose windows (50 frames every 20) give the L2P statistics")(
      "test", po::value(&test)->default_value("5"),
      "test subjects (windows of 65 frames every 40)")(
      "lengths", po::value(&lengths_text)->default_value("5,15,30,45"),
      "transition lengths, comma-separated")("json", "print JSON instead of the table")(
      "forward", po::value(&forward_text)->default_value("+Y"),
      "the root joint's local forward axis used for facing (LaFAN1: +Y), or auto")(
      "model", po::value(&models)->multitoken()->composing(),
      "trained model file(s) to evaluate as well")(
      "ik", po::value(&ik_mode)->default_value("legs"),
      "IK on model predictions before scoring: none | legs | limbs")(
      "keys", po::value(&keys)->default_value(keys),
      "none | mid: every method is also given the frame at the gap's middle")(
      "root", po::value(&root)->default_value(root),
      "none | keep: every method is given the ground truth's root path (position on the "
      "ground and facing) inside the gap")(
      "foot-lock", po::value(&foot_lock)->default_value(foot_lock),
      "off | auto: also score each --model with silk fill's --foot-lock auto");
  AddFillMethodOptions(options);
  AddJointMapOption(options);
  AddDeviceOption(options);
  AddGemmOption(options);
  po::variables_map vm;
  if (!ParseOrHelp(args, "eval", "--data DIR [DIR ...] [options]",
                   "Scores the LaFAN1 in-betweening benchmark (Harvey et al. 2020): L2Q, L2P and "
                   "NPSS on the\ntransition frames of every test window, for the zero-velocity "
                   "and interpolation baselines.\nThe same windows are truncated for every "
                   "length. See docs/benchmark.md.",
                   options, po::positional_options_description(), vm)) {
    return 0;
  }
  const std::string device = DeviceOption(vm);

  BenchmarkOptions benchmark_options;
  benchmark_options.folders = folders;
  benchmark_options.train_subjects = ParseSubjectList(train);
  benchmark_options.test_subjects = ParseSubjectList(test);
  if (forward_text == "auto") {
    benchmark_options.detect_forward = true;
  } else {
    benchmark_options.forward = ParseForwardAxis(forward_text);
  }
  const std::vector<int> lengths =
      ParseLengths(lengths_text, benchmark_options.test_window - benchmark_options.context - 1);
  CheckChoice("keys", keys, {"none", "mid"});
  CheckChoice("root", root, {"none", "keep"});
  CheckChoice("foot-lock", foot_lock, {"off", "auto"});
  if (foot_lock == "auto" && models.empty()) throw Error("--foot-lock auto needs a --model");
  const FillMethod method_options = FillMethodOptions(vm);
  EvalCondition condition;
  condition.key_mid = keys == "mid";
  condition.root_keep = root == "keep";
  std::string conditions;
  if (condition.key_mid) conditions = "the key at the gap's middle (--keys mid)";
  if (condition.root_keep)
    conditions +=
        std::string(conditions.empty() ? "" : "; ") + "the ground truth's root path (--root keep)";
  ParseIkMode(ik_mode);  // a bad --ik fails before the data is loaded

  const bool tty = isatty(STDERR_FILENO) != 0;
  // Clips of another rig than the model's are scored through the joint map.
  if (models.size() == 1) {
    const std::vector<std::string> files = SelectBvhFiles(folders, {});
    auto model = std::make_unique<Inbetweener>(models[0], device);
    if (!SameJointTree(ReadBvhFile(files.front()).skeleton, model->skeleton())) {
      if (condition.key_mid || condition.root_keep)
        throw Error("--keys and --root: not with clips of another rig than the model's");
      FillMethod fill_method = method_options;
      fill_method.model = model.get();
      OtherRigEvalOptions rig_options;
      rig_options.lengths = ParseLengths(lengths_text, rig_options.window - kContextFrames - 1);
      rig_options.foot_lock = foot_lock == "auto";
      const std::string map_option = JointMapOption(vm);
      if (map_option != "auto") rig_options.joint_map = map_option;
      if (tty)
        rig_options.progress = [](const std::string& line) {
          std::fprintf(stderr, "\r\033[Ksilk eval: %s", line.c_str());
          std::fflush(stderr);
        };
      const std::string name = models[0].substr(models[0].find_last_of('/') + 1);
      const OtherRigEval eval = EvaluateOnOtherRig(files, fill_method, name, rig_options);
      std::fprintf(stderr, "%ssilk eval: %d files, %d windows through the joint map\n",
                   tty ? "\r\033[K" : "", eval.files, eval.windows);
      PrintOtherRig(eval, rig_options, folders, vm.count("json") > 0);
      return 0;
    }
  }
  if (tty) {
    benchmark_options.progress = [](const std::string& line) {
      std::fprintf(stderr, "\r\033[Ksilk eval: loading %s", line.c_str());
      std::fflush(stderr);
    };
  }
  const auto start = std::chrono::steady_clock::now();
  const Benchmark benchmark = LoadBenchmark(benchmark_options);
  std::vector<Method> methods = {
      GroundTruthMethod(benchmark_options.context),
      ZeroVelocityMethod(benchmark_options.context, condition, benchmark.forward),
      InterpolationMethod(benchmark_options.context, condition, benchmark.forward)};
  bool averaged = false;  // the mirror average is on (the same for every model of one rig)
  const FillMethod& fill_method = method_options;
  bool blended = false;  // a model's interpolation blend is used
  for (const std::string& model : models)
    for (Method& m : ModelMethods(model, benchmark, ik_mode, device, condition, foot_lock == "auto",
                                  fill_method, &averaged, &blended))
      methods.push_back(std::move(m));
  const double load_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::fprintf(stderr,
               "%ssilk eval: %zu train + %zu test files loaded in %.1f s; %zu test windows, "
               "%d statistics windows; scoring %zu method(s) x %zu length(s)\n",
               tty ? "\r\033[K" : "", benchmark.train_files.size(), benchmark.test_files.size(),
               load_seconds, benchmark.windows.size(), benchmark.stats.window_count, methods.size(),
               lengths.size());

  std::vector<MethodScores> scores;
  for (const Method& method : methods) {
    MethodScores s;
    s.name = method.name;
    for (int n : lengths) s.by_length.push_back(EvaluateMethod(benchmark, method, n));
    scores.push_back(s);
  }
  if (vm.count("json")) {
    PrintJson(benchmark, benchmark_options, lengths, scores, condition, method_options.end_correction,
              averaged, blended);
  } else {
    const std::string model_output =
        models.empty()
            ? ""
            : (method_options.end_correction ? "end correction on, as silk fill writes it "
                                        "(--end-correction off: the raw output)"
                                      : "raw (--end-correction off)") +
                  std::string(averaged ? "; mirror average (--mirror-average off: one fill)"
                                       : "; one fill (no mirror average)") +
                  std::string(blended ? "; interpolation blend for short gaps "
                                        "(--interpolation-blend off: the model alone)"
                                      : "");
    PrintTable(benchmark, benchmark_options, lengths, scores, conditions, model_output);
  }
  return 0;
}

const Registration kRegistration{"eval", "LaFAN1 benchmark: L2Q/L2P/NPSS of the baselines", &Run};

}  // namespace

}  // namespace silk::cli
