#pragma once

// Shared by the libFuzzer targets (tests/fuzz/README.md): a property that fails stops the
// fuzzer with the message and the input saved as crash-*.

#include <cstdio>
#include <cstdlib>
#include <string>

#define SILK_FUZZ_CHECK(condition, message)                                                        \
  do {                                                                                             \
    if (!(condition)) {                                                                            \
      std::fprintf(stderr, "property failed: %s: %s\n", #condition, std::string(message).c_str()); \
      std::abort();                                                                                \
    }                                                                                              \
  } while (0)
