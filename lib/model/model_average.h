#pragma once

// Checkpoint averaging: the element-wise mean of the weights of model files saved by one
// training run, e.g. its last few checkpoints (docs/training.md, "Averaging checkpoints").

#include <string>
#include <vector>

#include "lib/model/model_file.h"

namespace silk {

// The mean of `models` (at least two; `names` names each in errors). They must agree in
// sizes, skeleton, feature layout and tensor names and shapes, and their normalisation
// statistics (norm.*) must be bit-identical (one run's). Each element is summed in double in
// the order given and rounded to float32 once. The metadata is that of the model with the
// highest training step (the first of them on a tie), with training_options.averaged_steps =
// every model's step in the order given. Throws silk::Error "NAME: what differs".
ModelFile AverageModels(const std::vector<ModelFile>& models,
                        const std::vector<std::string>& names);

}  // namespace silk
