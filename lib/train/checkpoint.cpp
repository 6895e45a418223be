#include "lib/train/checkpoint.h"

#include <filesystem>
#include <system_error>

#include "lib/util/error.h"
#include "lib/util/text.h"

namespace silk {

namespace {

namespace fs = std::filesystem;

bool IsModelTensor(const std::string& name) {
  return name.rfind("adam.", 0) != 0;  // a resume file holds the optimiser state only
}

}  // namespace

std::string ResumePathOf(const std::string& model_path) { return model_path + ".resume"; }
std::string KeptCheckpointPathOf(const std::string& model_path, int64_t step) {
  const std::string suffix = ".safetensors";
  const bool has_suffix = model_path.size() > suffix.size() &&
                          model_path.compare(model_path.size() - suffix.size(), suffix.size(),
                                             suffix) == 0;
  const std::string stem =
      has_suffix ? model_path.substr(0, model_path.size() - suffix.size()) : model_path;
  return stem + ".step-" + std::to_string(step) + (has_suffix ? suffix : "");
}
std::string NextModelPathOf(const std::string& model_path) { return model_path + ".next"; }

uint64_t TensorsChecksum(const std::map<std::string, HostTensor>& tensors) {
  uint64_t hash = Fnv1a64(nullptr, 0);
  for (const auto& [name, tensor] : tensors) {
    hash = Fnv1a64(name.data(), name.size() + 1, hash);  // with the terminating 0
    for (int64_t d : tensor.shape) hash = Fnv1a64(&d, sizeof d, hash);
    hash = Fnv1a64(tensor.data.data(), tensor.data.size() * sizeof(float), hash);
  }
  return hash;
}

void SaveCheckpoint(const std::string& model_path, const ModelFile& model, ResumeFile resume) {
  for (const auto& [name, tensor] : resume.tensors)
    if (IsModelTensor(name))
      throw Error("internal: resume state holds the model tensor '" + name + "'");
  resume.state["model_checksum"] = Hex64(TensorsChecksum(model.tensors));
  const std::string next = NextModelPathOf(model_path);
  SaveModelFile(next, model);
  SaveResumeFile(ResumePathOf(model_path), resume);
  std::error_code error;
  fs::rename(next, model_path, error);
  if (error) throw Error("cannot rename " + next + " to " + model_path + ": " + error.message());
}

Checkpoint LoadCheckpoint(const std::string& model_path) {
  const std::string resume_path = ResumePathOf(model_path);
  Checkpoint checkpoint;
  checkpoint.resume = LoadResumeFile(resume_path);
  ResumeFile& resume = checkpoint.resume;
  if (!resume.state.contains("model_checksum")) {
    // Version 1: the weights ("weights.NAME") and the statistics are in the resume file.
    std::map<std::string, HostTensor> optimiser;
    for (auto& [name, tensor] : resume.tensors) {
      if (name.rfind("weights.", 0) == 0)
        checkpoint.model.tensors[name.substr(8)] = std::move(tensor);
      else if (name.rfind("norm.", 0) == 0)
        checkpoint.model.tensors[name] = std::move(tensor);
      else
        optimiser[name] = std::move(tensor);
    }
    resume.tensors = std::move(optimiser);
    if (checkpoint.model.tensors.empty())
      throw Error(resume_path + ": holds neither weights nor the checksum of a model file");
    return checkpoint;
  }
  const std::string wanted = resume.state.at("model_checksum").get<std::string>();
  const std::string next = NextModelPathOf(model_path);
  if (fs::exists(model_path)) {
    checkpoint.model = LoadModelFile(model_path);
    if (Hex64(TensorsChecksum(checkpoint.model.tensors)) == wanted) {
      std::error_code ignored;
      fs::remove(next, ignored);  // a checkpoint that died before its resume file was written
      return checkpoint;
    }
  }
  if (fs::exists(next)) {
    ModelFile pending = LoadModelFile(next);
    if (Hex64(TensorsChecksum(pending.tensors)) == wanted) {
      // Killed between the resume file and the rename: finish the checkpoint.
      std::error_code error;
      fs::rename(next, model_path, error);
      if (error)
        throw Error("cannot rename " + next + " to " + model_path + ": " + error.message());
      checkpoint.model = std::move(pending);
      return checkpoint;
    }
  }
  throw Error(resume_path + " (step " + std::to_string(resume.step) +
              ") belongs to other weights than " + model_path +
              (fs::exists(model_path)
                   ? " (step " + std::to_string(checkpoint.model.meta.training_step) + ")"
                   : std::string(" (missing)")) +
              ": the two files are not one checkpoint");
}

}  // namespace silk
