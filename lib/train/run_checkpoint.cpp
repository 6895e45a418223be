#include "lib/train/run_checkpoint.h"

#include <functional>
#include <string_view>
#include <utility>
#include <vector>

#include "lib/model/model_io.h"
#include "lib/train/checkpoint.h"

namespace silk {
namespace {

HostTensor FlatTensor(std::vector<float> values) {
  const int64_t n = static_cast<int64_t>(values.size());
  return HostTensor({n}, std::move(values));
}

}  // namespace

void WriteTrainingCheckpoint(const std::string& model_path, int64_t step, const SilkModel& model,
                             const Normalisation& norm, const ModelRecord& record,
                             const AdamW& optimiser, ResumeState state, bool keep) {
  state.adam_step = optimiser.step();
  ResumeFile resume;
  resume.step = step;
  resume.state = ResumeStateJson(state);
  std::vector<float> m, v;
  optimiser.SaveState(&m, &v);
  resume.tensors["adam.m"] = FlatTensor(std::move(m));
  resume.tensors["adam.v"] = FlatTensor(std::move(v));
  ModelFile file = MakeModelFile(model, norm, record.skeleton, record.feature_layout, step,
                                 record.training_options);
  // The model file (as M.next), then the resume file naming its tensors, then the rename: a kill
  // at any point leaves a pair that LoadCheckpoint reads (lib/train/checkpoint.h).
  SaveCheckpoint(model_path, file, std::move(resume));
  if (keep) SaveModelFile(KeptCheckpointPathOf(model_path, step), file);
}

void ConfirmIdenticalWeights(const ProcessGroup& group, const cl::Runtime& rt,
                             const SilkModel& model, AdamW& optimiser, int64_t step,
                             const SayLine& say) {
  if (!group.distributed()) return;
  std::vector<float> values = Download(rt, model.flat_values());
  const uint64_t hash = std::hash<std::string_view>{}(std::string_view(
      reinterpret_cast<const char*>(values.data()), values.size() * sizeof(float)));
  uint64_t lowest, highest;
  group.MinMax(hash, &lowest, &highest);
  if (lowest == highest) return;
  say("warning: the ranks' weights differ at step " + std::to_string(step) +
      "; going on with rank 0's");
  group.Broadcast(values.data(), values.size());
  Upload(rt, model.flat_values(), values);
  std::vector<float> m, v;
  optimiser.SaveState(&m, &v);
  group.Broadcast(m.data(), m.size());
  group.Broadcast(v.data(), v.size());
  optimiser.LoadState(m, v, optimiser.step());
}

}  // namespace silk
