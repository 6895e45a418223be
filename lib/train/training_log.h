#pragma once

// M.log.csv (docs/training.md, "The log"): a header and one row per logged step, each appended
// and flushed as it is made, so that a kill leaves every row written before it.

#include <cstdint>
#include <fstream>
#include <string>

namespace silk {

struct TrainingLogRow {
  int64_t step = 0;
  double loss = 0;
  double validation_loss = -1;            // -1: no validation yet
  double validation_position_error = -1;  // likewise
  double lr = 0;
  double grad_norm = 0;
  double samples_per_second = 0;
  double elapsed_seconds = 0;
};

class TrainingLog {
 public:
  inline static const char kHeader[] =
      "step,loss,validation_loss,validation_position_error,lr,grad_norm,samples_per_second,"
      "elapsed_seconds";

  // Writes `path` anew (atomically) with the header and, for a resumed run, the old log's rows
  // of steps 1..`resumed_step` (the later ones, made after the checkpoint by a run that was then
  // killed, are made again; -1: a new run, no rows kept). A row cut short by a kill, a blank or
  // foreign line is dropped, not parsed. Then opens it for Append.
  void Open(const std::string& path, int64_t resumed_step);
  void Append(const TrainingLogRow& row);

 private:
  std::ofstream file_;
};

}  // namespace silk
