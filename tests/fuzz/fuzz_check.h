#pragma once

// Shared by the libFuzzer targets (tests/fuzz/README.md): a property that fails stops the
// fuzzer with the message (libFuzzer saves the input as a crash-* artifact).

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "lib/util/error.h"

namespace silk::fuzz {

[[noreturn]] inline void Fail(const std::string& what) {
  std::fprintf(stderr, "property failed: %s\n", what.c_str());
  std::abort();
}

inline void Check(bool condition, const std::string& what) {
  if (!condition) Fail(what);
}

inline std::string Bytes(const uint8_t* data, size_t size) {
  return std::string(reinterpret_cast<const char*>(data), size);
}

// `read()` into *out; false if it refused the input with silk::Error (any other exception
// escapes: a finding).
template <typename T, typename Read>
bool Accepts(Read read, T* out) {
  try {
    *out = read();
    return true;
  } catch (const Error&) {
    return false;
  }
}

// `step()`'s result; a silk::Error is a failed property: "WHAT: the message".
template <typename Step>
auto MustSucceed(const char* what, Step step) -> decltype(step()) {
  try {
    return step();
  } catch (const Error& e) {
    Fail(std::string(what) + ": " + e.what());
  }
}

}  // namespace silk::fuzz
