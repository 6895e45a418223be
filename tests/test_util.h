#pragma once

// Small helpers shared by the test binaries of every tier.

#include <filesystem>
#include <functional>
#include <string>

#include "lib/model/model_config.h"
#include "lib/util/error.h"

namespace silk::test {

// The sizes of the small model files the file-format tests write (no model is built from them).
inline ModelConfig SmallModelSizes() {
  ModelConfig c;
  c.preset = "tiny";
  c.d_model = 4;
  c.layers = 1;
  c.heads = 2;
  c.d_ff = 8;
  c.d_in = 3;
  c.d_out = 2;
  return c;
}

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
