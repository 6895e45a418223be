#pragma once

// The driver of CLBlast's tuner executables (Debian's clblast-utils) that `silk tune` runs: the
// tuner's command line for a GEMM shape, running it for a time budget, and reading the best
// configuration from its table.

#include <cstddef>
#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "lib/compute/device.h"

namespace silk::cl::tuner {

struct Shape3 {
  int64_t m, n, k;
  double product() const { return static_cast<double>(m) * n * k; }
};

// The best configuration a tuner reported (a row whose status is "results match").
struct TunerBest {
  std::map<std::string, size_t> parameters;
  double gflops = 0;
  int configurations = 0;  // rows that ran and matched the reference
  bool finished = false;   // the tuner exited by itself before the deadline
};

// Parses one line of a CLBlast tuner's table into `best` (ANSI colours ignored). `names` is the
// latest "Parameters explored:" list, updated when the line is one. A better row is reported on
// stderr as "silk tune: LABEL: G GFLOP/s (configuration N)".
void ParseTunerLine(const std::string& raw, std::vector<std::string>& names, TunerBest& best,
                    const std::string& label);

// Runs `tuner args...` in `folder` (the tuners write JSON files into the current folder) until
// it exits or `seconds` pass, then stops it. Throws silk::Error if it fails without a result.
TunerBest RunTuner(const std::string& tuner, const std::vector<std::string>& args,
                   const std::string& folder, double seconds, const std::string& label);

// The tuners' -platform and -device: indices in clGetPlatformIDs / clGetDeviceIDs order.
std::pair<int, int> TunerIndices(const DeviceInfo& chosen);

// The tuner arguments for one shape (float32, 2 runs, `fraction` of the configurations).
std::vector<std::string> ShapeArgs(const Shape3& s, int platform, int device, double fraction);

}  // namespace silk::cl::tuner
