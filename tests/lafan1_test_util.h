#pragma once

// The LaFAN1-partial benchmark (SILK_SHARED_DATA/lafan1, default subjects), loaded once per
// test binary.

#include <string>

#include "lib/eval/lafan1.h"

namespace silk::test {

inline const Benchmark& LaFan1PartialBenchmark() {
  static const Benchmark benchmark = [] {
    BenchmarkOptions options;
    options.folders = {std::string(SILK_SHARED_DATA) + "/lafan1"};
    return LoadBenchmark(options);
  }();
  return benchmark;
}

}  // namespace silk::test
