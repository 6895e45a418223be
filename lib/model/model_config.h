#pragma once

// The model's sizes (one definition: the SILK model, the model file's metadata and the resume
// state all hold a ModelConfig).

#include <nlohmann/json.hpp>
#include <string>

namespace silk {

struct ModelConfig {
  std::string preset = "custom";
  int d_model = 0;
  int layers = 0;
  int heads = 0;
  int d_ff = 0;
  int d_in = 0;
  int d_out = 0;
  // --keypos: TST's keyframe-position embedding. Frame i of a window of T frames (the target
  // keyframe last) gets keypos.l2(PReLU(keypos.l1((i - 9, T - 1 - i)))) added to the input
  // projection's output. Parameters keypos.* exist only when it is on.
  bool keypos = false;

  // tiny (64, 2, 4, 256), small (256, 4, 8, 1024), paper (1024, 6, 8, 4096). Throws
  // silk::Error for an unknown name.
  static ModelConfig Preset(const std::string& name, int d_in, int d_out);
  // Throws silk::Error unless every size is positive and d_model divides by heads.
  void Validate() const;
  int d_head() const { return d_model / heads; }

  // The integer sizes by name, in file order: the one list that the model file, the resume
  // state and `silk info` read and write (keypos is part of the feature layout instead).
  template <typename Visit>
  void ForEachSize(Visit&& visit) {
    visit("d_model", d_model);
    visit("layers", layers);
    visit("heads", heads);
    visit("d_ff", d_ff);
    visit("d_in", d_in);
    visit("d_out", d_out);
  }
  template <typename Visit>
  void ForEachSize(Visit&& visit) const {
    const_cast<ModelConfig*>(this)->ForEachSize(
        [&](const char* name, int& value) { visit(name, static_cast<const int&>(value)); });
  }
};

// {"preset", "d_model", "layers", "heads", "d_ff", "d_in", "d_out"}.
nlohmann::json ModelConfigJson(const ModelConfig& config);

}  // namespace silk
