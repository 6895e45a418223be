// silk average: the mean of the weights of several checkpoints of one training run.

#include <iostream>
#include <string>
#include <vector>

#include "cli/command.h"
#include "cli/options.h"
#include "lib/model/model_average.h"
#include "lib/model/model_file.h"
#include "lib/model/model_io.h"
#include "lib/util/error.h"

namespace silk::cli {
namespace {

int Run(const Args& args) {
  namespace po = boost::program_options;
  std::vector<std::string> inputs;
  po::options_description opts("options");
  opts.add_options()("model", po::value(&inputs)->multitoken(),
                     "model files of one training run (at least two)");
  AddOutputOption(opts, "the averaged model file (required; written atomically)");
  po::positional_options_description positional;
  positional.add("model", -1);
  po::variables_map vm;
  if (!ParseOrHelp(args, "average", "MODEL MODEL [MODEL ...] -o OUT.safetensors",
                   "Writes the element-wise mean of the weights of model files saved by one "
                   "training run (checkpoint averaging, e.g. the last checkpoints of a run): "
                   "they must have the same sizes, skeleton, feature layout and normalisation "
                   "statistics. The result has the metadata of the newest one (highest step) "
                   "and lists every input's step as averaged_steps in its training options. "
                   "See docs/training.md, \"Averaging checkpoints\".",
                   opts, positional, vm))
    return 0;
  const std::string out = OutputOption(vm, "");
  if (out.empty()) throw Error("give the output file with -o");
  if (inputs.size() < 2)
    throw Error("averaging needs at least two model files, got " + std::to_string(inputs.size()));
  std::vector<ModelFile> models;
  for (const std::string& path : inputs) models.push_back(LoadModelFile(path));
  ModelFile mean = AverageModels(models, inputs);
  NameInitFromByFile(&mean.meta.training_options);
  SaveModelFile(out, mean);
  std::cerr << "silk average: " << models.size() << " models (steps "
            << mean.meta.training_options["averaged_steps"].dump() << ") -> " << out << "\n";
  return 0;
}

const Registration kRegistration{"average", "mean of the weights of checkpoints of one run", &Run};

}  // namespace
}  // namespace silk::cli
