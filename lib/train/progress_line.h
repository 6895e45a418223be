#pragma once

// silk train's progress lines on stderr (docs/training.md, "The progress line"), each printed
// after "silk train: ".

#include <cstdint>
#include <string>

namespace silk {

// Whole seconds as "4m05s", from an hour on as "1h02m".
std::string DurationText(double seconds);

struct StepFigures {
  int64_t step = 0, steps = 0;  // the step made and the run's total
  double loss = 0;              // mean training loss since the last line
  double validation_loss = -1;  // the last validation (-1: none yet)
  double validation_position_error = -1;
  double lr = 0;
  double samples_per_second = 0;
  double eta_seconds = 0;
};

// "step S/N  loss L  val V (P cm)  lr R  N samples/s  ETA T" ("val -" before a validation).
std::string StepLine(const StepFigures& figures);

}  // namespace silk
