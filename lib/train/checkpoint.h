#pragma once

// A training checkpoint is two files: the model file M (weights, normalisation statistics,
// metadata; what `silk fill` reads) and M.resume (format "silk-resume" version 2: only what M
// does not hold: the AdamW moments and the trainer's JSON state: RNG, sampler position,
// schedule, validation figures), which names the checksum of M's tensors, so that a resume file
// is never paired with other weights. docs/training.md "Checkpoints".
//
// Writing (SaveCheckpoint): M.next (the new model file, atomically), then M.resume (atomically),
// then M.next is renamed onto M. A process killed between the last two leaves M.resume naming
// M.next's tensors; LoadCheckpoint then finishes the rename. Killed before, M and M.resume still
// match (the stale M.next is removed).

#include <cstdint>
#include <map>
#include <string>

#include "lib/model/model_file.h"

namespace silk {

std::string ResumePathOf(const std::string& model_path);     // M.resume
// --keep-checkpoints: the copy of step N's model file, M.step-N.safetensors for M =
// X.safetensors (else M.step-N), so that a glob lists a run's checkpoints for silk average.
std::string KeptCheckpointPathOf(const std::string& model_path, int64_t step);
std::string NextModelPathOf(const std::string& model_path);  // M.next

// FNV-1a 64 of every tensor's name, shape and float32 bytes, in name order.
uint64_t TensorsChecksum(const std::map<std::string, HostTensor>& tensors);

struct Checkpoint {
  ModelFile model;    // weights ("inp.weight", ...) and the norm.* tensors
  ResumeFile resume;  // resume.tensors: "adam.m", "adam.v"
};

// Writes the pair as described above. `resume.tensors` must hold the optimiser state only;
// its state gets "model_checksum".
void SaveCheckpoint(const std::string& model_path, const ModelFile& model, ResumeFile resume);

// Reads M.resume and the model file it belongs to. A version-1 resume file (weights inside) is
// read whole, M not needed. Throws silk::Error naming both files when M (and M.next) hold other
// tensors than M.resume names.
Checkpoint LoadCheckpoint(const std::string& model_path);

}  // namespace silk
