// libFuzzer target: the resume-file reader (checksums skipped as in fuzz_model_file). Any bytes
// either load or throw silk::Error; a loaded file writes back to bytes that load the same.

#include <cstddef>
#include <cstdint>
#include <string>

#include "dataio/error.h"
#include "lib/model_file.h"
#include "tests/fuzz/fuzz_check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  silk::ResumeFile resume;
  try {
    resume = silk::ParseResumeFile(bytes, "fuzz.resume");
  } catch (const silk::Error&) {
    return 0;
  }
  silk::TensorFile file;
  file.format = silk::kResumeFormat;
  file.metadata["step"] = std::to_string(resume.step);
  file.metadata["state"] = resume.state.dump();
  file.tensors = resume.tensors;
  silk::ResumeFile back;
  try {
    back = silk::ParseResumeFile(silk::FormatTensorFile(file, "fuzz.resume"), "rewritten");
  } catch (const silk::Error& e) {
    SILK_FUZZ_CHECK(false, std::string("the reader refused the writer's bytes: ") + e.what());
  }
  SILK_FUZZ_CHECK(back.step == resume.step && back.state == resume.state, "metadata changed");
  for (const auto& [name, tensor] : resume.tensors) {
    SILK_FUZZ_CHECK(back.tensors.count(name) && back.tensors.at(name).shape == tensor.shape,
                    "tensor " + name + " changed");
  }
  return 0;
}
