// silk train: BVH folders to a trained SILK model.

#include <iostream>

#include "cli/command.h"
#include "cli/options.h"
#include "lib/eval/lafan1.h"
#include "lib/train/distributed.h"
#include "lib/train/trainer.h"
#include "lib/util/error.h"

namespace silk::cli {
namespace {

std::vector<std::string> SplitCommas(const std::string& text) {
  std::vector<std::string> out;
  size_t begin = 0;
  while (begin <= text.size()) {
    size_t end = text.find(',', begin);
    if (end == std::string::npos) end = text.size();
    if (end > begin) out.push_back(text.substr(begin, end - begin));
    begin = end + 1;
  }
  return out;
}

bool g_training = false;  // options parsed, Train called

int RunTrain(const Args& args) {
  namespace po = boost::program_options;
  TrainOptions o;
  std::string subjects, validation, pose_space = "root", velocity = "input", fill = "zeros",
                                    mirror = "auto", gap_draw;
  double dropout = 0;
  int d_model = 0, layers = 0, heads = 0, d_ff = 0;
  po::options_description opts("options");
  opts.add_options()("data", po::value(&o.data)->required()->multitoken(),
                     "BVH folders (or files); repeatable")(
      "subjects", po::value(&subjects), "subjects to train on, e.g. 1-4 (by the subjectN token)")(
      "validation-takes", po::value(&validation),
      "held-out takes, comma-separated file names without .bvh ('' = none; default "
      "walk4_subject1,push1_subject2 when present, else the last take)");
  AddOutputOption(opts, "model file to write (default " + o.out + ")");
  AddPresetOption(opts);
  opts.add_options()("d-model", po::value(&d_model),
                     "free size: model width (overrides the preset)")("layers", po::value(&layers),
                                                                      "free size: encoder layers")(
      "heads", po::value(&heads), "free size: attention heads")("d-ff", po::value(&d_ff),
                                                                "free size: feed-forward width")(
      "batch", po::value(&o.batch)->default_value(o.batch),
      "windows per batch (under mpirun: per rank)")(
      "shard", po::value(&o.shard)->default_value(o.shard),
      "windows per gradient shard: a batch is computed in shards of at most this many windows "
      "whose gradients are summed in a fixed order (N ranks of B = one process of N x B, bit "
      "for bit, when both use the same shard size)")(
      "steps", po::value(&o.steps)->default_value(o.steps), "total optimiser steps")(
      "warmup", po::value(&o.warmup)->default_value(o.warmup), "Noam warm-up steps")(
      "lr-factor", po::value(&o.lr_factor)->default_value(o.lr_factor),
      "Noam factor: lr = factor * d_model^-0.5 * min(s^-0.5, s * warmup^-1.5)")(
      "lr-cooldown", po::value(&o.lr_cooldown)->default_value(o.lr_cooldown),
      "the last N steps of --steps scale that rate linearly down towards zero (the last step "
      "has 1/N of it; 0 = none, the design's schedule; a resumed run: as given now)")(
      "seed", po::value(&o.seed)->default_value(o.seed), "initialisation and data-order seed");
  AddDeviceOption(opts);
  opts.add_options()(
      "checkpoint-every", po::value(&o.checkpoint_every)->default_value(o.checkpoint_every),
      "steps between checkpoints")("log-every", po::value(&o.log_every)->default_value(o.log_every),
                                   "steps between progress lines / CSV rows")(
      "validate-every", po::value(&o.validate_every)->default_value(o.validate_every),
      "steps between validations")(
      "validation-windows", po::value(&o.validation_windows)->default_value(o.validation_windows),
      "at most this many held-out windows are scored")("resume", po::bool_switch(&o.resume),
                                                       "continue from OUT.resume")(
      "keep-checkpoints", po::bool_switch(&o.keep_checkpoints),
      "also keep each checkpoint's model file as OUT-stem.step-N.safetensors (for silk "
      "average; about 13 MB each for the small preset)")(
      "pose-space", po::value(&pose_space)->default_value(pose_space), "ablation: root | local")(
      "velocity", po::value(&velocity)->default_value(velocity), "ablation: none | input | full")(
      "fill", po::value(&fill)->default_value(fill), "ablation: missing frames zeros | slerp")(
      "keypos", po::bool_switch(&o.data_options.keyframe_position),
      "ablation: keyframe-position embedding")(
      "window-offset", po::value(&o.data_options.window_offset)->default_value(5),
      "frames between training windows (the paper's 5; 20 is the old default)")(
      "max-missing", po::value(&o.data_options.max_missing)->default_value(kMaxMissing),
      "longest gap drawn in training (the design's 30); windows are 10 + N + 2 frames")(
      "extra-keys", po::value(&o.extra_keys)->default_value(0.0),
      "probability per window of 1-3 known frames inside the gap (adds the known-mask inputs)")(
      "known-root", po::value(&o.known_root)->default_value(0.0),
      "probability per window of a known root path inside the gap (adds the known-mask inputs)")(
      "mirror", po::value(&mirror)->default_value(mirror)->implicit_value("on"),
      "auto | on | off: also train on every training take mirrored left/right (joints paired "
      "by name; needs a symmetric rest pose, as LaFAN1's). auto: when the rig is symmetric "
      "(a resumed run: as its checkpoint); --mirror alone: on")(
      "gap-draw", po::value(&gap_draw),
      "uniform | inverse: how each step draws its gap length in 5..max-missing; inverse: "
      "with probability proportional to 1/length, so short gaps come more often (default: "
      "inverse; uniform is the design's; a resumed run: as its checkpoint)")(
      "dropout", po::value(&dropout),
      "probability of dropping each element of every sublayer's output in training (default 0, "
      "the design's; a resumed run: as its checkpoint)")(
      "init-from", po::value(&o.init_from),
      "start from this model file's weights, statistics, sizes and step (fine-tune; new input "
      "columns start at zero)");
  po::positional_options_description positional;
  AddGemmOption(opts);
  po::variables_map vm;
  if (!ParseOrHelp(args, "train", "--data DIR... [options]",
                   "Trains a SILK model on BVH files of one skeleton. Writes OUT (the model), "
                   "OUT.resume (checkpoint for --resume), OUT.log.csv (the loss log; draw it with "
                   "silk plot) and OUT.cache/ (features per file). Progress goes to stderr; "
                   "Ctrl-C writes a checkpoint and stops. Under mpirun each local rank takes "
                   "one device: --device a,b,... lists one per rank, one selector matching "
                   "several devices gives them out in turn.",
                   opts, positional, vm))
    return 0;
  o.out = OutputOption(vm, o.out);
  o.device = DeviceOption(vm);
  const std::string preset = PresetOption(vm);
  if (!subjects.empty()) o.subjects = ParseSubjectList(subjects);
  if (vm.count("validation-takes")) o.validation_takes = SplitCommas(validation);
  o.data_options.pose_space = ParsePoseSpace(pose_space);
  o.data_options.velocity = ParseVelocityMode(velocity);
  o.data_options.fill = ParseMissingFill(fill);
  o.mirror = ParseMirrorMode(mirror);
  if (vm.count("gap-draw")) o.gap_draw = ParseGapDraw(gap_draw);
  if (vm.count("dropout")) o.dropout = dropout;
  o.sizes = ModelConfig::Preset(preset, 1, 1);
  if (d_model || layers || heads || d_ff) o.sizes.preset = "custom";
  if (d_model) o.sizes.d_model = d_model;
  if (layers) o.sizes.layers = layers;
  if (heads) o.sizes.heads = heads;
  if (d_ff) o.sizes.d_ff = d_ff;
  g_training = true;
  const TrainResult result = Train(o);
  return result.interrupted ? 130 : 0;
}

int Run(const Args& args) {
  try {
    return RunTrain(args);
  } catch (const OtherRankFailed&) {
    return 1;  // the failing rank printed the error
  } catch (const Error&) {
    // Under mpirun every rank parses the same command line: rank 0 alone says what is wrong.
    if (!g_training && ProcessGroup::LaunchedRank() > 0) return 1;
    throw;
  }
}

const Registration kRegistration{"train", "train a SILK model on BVH folders", &Run};

}  // namespace
}  // namespace silk::cli
