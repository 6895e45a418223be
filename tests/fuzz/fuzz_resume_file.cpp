// libFuzzer target: the resume-file reader (checksums skipped as in fuzz_model_file). Any bytes
// either load or throw silk::Error; a loaded file writes back to bytes that load the same.

#include "lib/model/model_file.h"
#include "tests/fuzz/fuzz_check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace silk;
  const std::string bytes = fuzz::Bytes(data, size);
  ResumeFile resume;
  if (!fuzz::Accepts([&] { return ParseResumeFile(bytes, "fuzz.resume"); }, &resume)) return 0;
  TensorFile file;
  file.format = kResumeFormat;
  file.metadata["step"] = std::to_string(resume.step);
  file.metadata["state"] = resume.state.dump();
  file.tensors = resume.tensors;
  const ResumeFile back = fuzz::MustSucceed("the reader refused the writer's bytes", [&] {
    return ParseResumeFile(FormatTensorFile(file, "fuzz"), "rewritten");
  });
  fuzz::Check(back.step == resume.step && back.state == resume.state, "metadata changed");
  for (const auto& [name, tensor] : resume.tensors) {
    fuzz::Check(back.tensors.count(name) && back.tensors.at(name).shape == tensor.shape,
                "tensor " + name + " changed");
  }
  return 0;
}
