#pragma once

// The trainer's JSON state in a resume file (ResumeFile::state, lib/model/model_file.h; the
// step and the AdamW moments are beside it): what --resume needs back beyond the weights and
// statistics of the model file. docs/training.md, "Resume".
//
// ResumeStateJson writes every key; ParseResumeState reads them back, each checked for its type
// before any is used, so that a hand-edited or wrongly written file is one error line naming the
// file and the key. The keys marked optional are absent in checkpoints from before they existed,
// and read as their defaults here.

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <random>
#include <string>

#include "lib/train/corpus.h"
#include "lib/windows/layout.h"

namespace silk {

struct ResumeState {
  nlohmann::json config;          // ModelConfigJson of the model's sizes
  nlohmann::json feature_layout;  // FeatureLayoutJson of the run
  std::mt19937_64 rng;            // draws the gap lengths (streamed as text)
  WindowSampler::Position sampler;
  // Optional keys, with what an older checkpoint did.
  int max_missing = kMaxMissing;  // --max-missing
  bool mirror = false;            // the training takes were also used mirrored
  GapDraw gap_draw = GapDraw::kUniform;
  double dropout = 0;
  std::optional<uint64_t> seed;  // --seed (recorded; a resumed run takes --seed as given)
  // AdamW's step count; absent: the resume file's step. They differ after --init-from, where
  // `step` goes on from the model file and AdamW counts from 0.
  std::optional<int64_t> adam_step;
  double validation_loss = -1;            // the last validation's L1 loss (-1: none yet)
  double validation_position_error = -1;  // and its position error
  double elapsed_seconds = 0;             // training-loop seconds of all runs so far
};

nlohmann::json ResumeStateJson(const ResumeState& state);

// Throws silk::Error "RESUME_PATH: KEY ... (a damaged resume file)" for a state that is not a
// JSON object, a required key missing, a key of the wrong type, a gap draw other than uniform /
// inverse, a dropout outside [0, 1) or an RNG text that does not parse. Keys it does not know
// (model_checksum, SaveCheckpoint's) are left alone.
ResumeState ParseResumeState(const nlohmann::json& state, const std::string& resume_path);

}  // namespace silk
