#include "lib/train/progress_line.h"

#include <cstdio>

namespace silk {

std::string DurationText(double seconds) {
  char text[32];
  const long s = static_cast<long>(seconds + 0.5);
  if (s >= 3600)
    std::snprintf(text, sizeof text, "%ldh%02ldm", s / 3600, (s / 60) % 60);
  else
    std::snprintf(text, sizeof text, "%ldm%02lds", s / 60, s % 60);
  return text;
}

std::string StepLine(const StepFigures& f) {
  char validation_text[64] = "-";  // no validation yet
  if (f.validation_loss >= 0)
    std::snprintf(validation_text, sizeof validation_text, "%.4f (%.2f cm)", f.validation_loss,
                  f.validation_position_error);
  char line[256];
  std::snprintf(line, sizeof line,
                "step %lld/%lld  loss %.4f  val %s  lr %.2e  %.0f samples/s  ETA %s",
                static_cast<long long>(f.step), static_cast<long long>(f.steps), f.loss,
                validation_text, f.lr, f.samples_per_second, DurationText(f.eta_seconds).c_str());
  return line;
}

}  // namespace silk
