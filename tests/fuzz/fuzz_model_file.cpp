// libFuzzer target: the model-file reader (built with FUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION,
// so checksums do not stop mutated files). Any bytes either load or throw silk::Error; a
// loaded model writes back to bytes that load the same.

#include <cstddef>
#include <cstdint>
#include <string>

#include "dataio/error.h"
#include "lib/model_file.h"
#include "tests/fuzz/fuzz_check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  silk::ModelFile model;
  try {
    model = silk::ParseModelFile(bytes, "fuzz.safetensors");
  } catch (const silk::Error&) {
    return 0;
  }
  silk::TensorFile file = silk::ParseTensorFile(bytes, "fuzz.safetensors", silk::kModelFormat,
                                                silk::kModelFormatVersion);
  const std::string written = silk::FormatTensorFile(file, "fuzz.safetensors");
  silk::TensorFile back;
  try {
    back =
        silk::ParseTensorFile(written, "rewritten", silk::kModelFormat, silk::kModelFormatVersion);
  } catch (const silk::Error& e) {
    SILK_FUZZ_CHECK(false, std::string("the reader refused the writer's bytes: ") + e.what());
  }
  SILK_FUZZ_CHECK(back.metadata == file.metadata, "metadata changed by a round trip");
  SILK_FUZZ_CHECK(back.tensors.size() == file.tensors.size(), "tensor count changed");
  return 0;
}
