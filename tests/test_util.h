#pragma once

// Small helpers shared by the test binaries of every tier.

#include <filesystem>
#include <functional>
#include <string>

#include "lib/util/error.h"

namespace silk::test {

// SILK_TEST_TMP/NAME, emptied and created.
inline std::filesystem::path FreshTestDir(const std::string& name) {
  const std::filesystem::path dir = std::filesystem::path(SILK_TEST_TMP) / name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

// The message of the silk::Error that `f` throws, or "(no error)".
inline std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

}  // namespace silk::test
