// libFuzzer target: the BVH reader. Any bytes either parse or throw silk::Error (anything
// else, a crash or a sanitizer report is a finding); what parses is a skeleton every silk
// reader accepts, and the writer's text reads back as the same clip and formats identically.

#include <cstddef>
#include <cstdint>
#include <string>

#include "dataio/bvh.h"
#include "dataio/error.h"
#include "tests/fuzz/fuzz_check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  silk::Motion motion;
  try {
    motion = silk::ParseBvh(text, "fuzz.bvh");
  } catch (const silk::Error&) {
    return 0;
  }
  std::string error;
  try {
    silk::ValidateSkeleton(motion.skeleton, "fuzz.bvh");
  } catch (const silk::Error& e) {
    error = e.what();
  }
  SILK_FUZZ_CHECK(error.empty(),
                  "the reader accepted a skeleton ValidateSkeleton refuses: " + error);
  std::string written;
  try {
    written = silk::FormatBvh(motion);
  } catch (const silk::Error& e) {
    SILK_FUZZ_CHECK(false, std::string("the writer refused an accepted clip: ") + e.what());
  }
  silk::Motion back;
  try {
    back = silk::ParseBvh(written, "rewritten.bvh");
  } catch (const silk::Error& e) {
    SILK_FUZZ_CHECK(false, std::string("the reader refused the writer's text: ") + e.what());
  }
  SILK_FUZZ_CHECK(back.skeleton == motion.skeleton, "skeleton changed by a round trip");
  SILK_FUZZ_CHECK(back.frame_count == motion.frame_count, "frame count changed");
  SILK_FUZZ_CHECK(silk::FormatBvh(back) == written, "formatting the re-read clip differs");
  return 0;
}
