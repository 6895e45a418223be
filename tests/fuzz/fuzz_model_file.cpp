// libFuzzer target: the model-file reader (built with FUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION,
// so checksums do not stop mutated files). Any bytes either load or throw silk::Error; a
// loaded model's container writes back to bytes that load the same.

#include "lib/model/model_file.h"
#include "tests/fuzz/fuzz_check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace silk;
  const std::string bytes = fuzz::Bytes(data, size);
  ModelFile model;
  if (!fuzz::Accepts([&] { return ParseModelFile(bytes, "fuzz.safetensors"); }, &model)) {
    return 0;
  }
  const TensorFile file =
      ParseTensorFile(bytes, "fuzz.safetensors", kModelFormat, kModelFormatVersion);
  const TensorFile back = fuzz::MustSucceed("the reader refused the writer's bytes", [&] {
    return ParseTensorFile(FormatTensorFile(file, "fuzz"), "rewritten", kModelFormat,
                           kModelFormatVersion);
  });
  fuzz::Check(back.metadata == file.metadata, "metadata changed by a round trip");
  fuzz::Check(back.tensors.size() == file.tensors.size(), "tensor count changed");
  return 0;
}
