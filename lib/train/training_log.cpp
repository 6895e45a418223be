#include "lib/train/training_log.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>

#include "lib/util/atomic_file.h"

namespace silk {

void TrainingLog::Open(const std::string& path, int64_t resumed_step) {
  const std::string header = kHeader;
  const auto commas = std::count(header.begin(), header.end(), ',');
  std::string text = header + "\n";
  std::ifstream old(path);
  std::string line;
  if (resumed_step >= 0 && std::getline(old, line)) {
    while (std::getline(old, line)) {
      if (std::count(line.begin(), line.end(), ',') != commas) continue;
      char* end = nullptr;
      const long long row_step = std::strtoll(line.c_str(), &end, 10);
      if (end == line.c_str() || *end != ',' || row_step < 1 || row_step > resumed_step) continue;
      text += line + "\n";
    }
  }
  WriteFileAtomically(path, text);
  file_.open(path, std::ios::app);
}

void TrainingLog::Append(const TrainingLogRow& r) {
  char row[256];
  std::snprintf(row, sizeof row, "%lld,%.6f,%.6f,%.4f,%.6e,%.4f,%.1f,%.1f",
                static_cast<long long>(r.step), r.loss, r.validation_loss,
                r.validation_position_error, r.lr, r.grad_norm, r.samples_per_second,
                r.elapsed_seconds);
  file_ << row << "\n" << std::flush;
}

}  // namespace silk
