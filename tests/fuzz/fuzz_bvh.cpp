// libFuzzer target: the BVH reader. Any bytes either parse or throw silk::Error (anything
// else, a crash or a sanitizer report is a finding); what parses is a skeleton every silk
// reader accepts, and the writer's text reads back as the same clip and formats identically.

#include "dataio/bvh.h"
#include "tests/fuzz/fuzz_check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace silk;
  const std::string text = fuzz::Bytes(data, size);
  Motion motion;
  if (!fuzz::Accepts([&] { return ParseBvh(text, "fuzz.bvh"); }, &motion)) return 0;
  fuzz::MustSucceed("ValidateSkeleton refuses an accepted skeleton", [&] {
    ValidateSkeleton(motion.skeleton, "fuzz.bvh");
    return 0;
  });
  const std::string written =
      fuzz::MustSucceed("the writer refused an accepted clip", [&] { return FormatBvh(motion); });
  const Motion back = fuzz::MustSucceed("the reader refused the writer's text",
                                        [&] { return ParseBvh(written, "rewritten.bvh"); });
  fuzz::Check(back.skeleton == motion.skeleton, "skeleton changed by a round trip");
  fuzz::Check(back.frame_count == motion.frame_count, "frame count changed");
  fuzz::Check(FormatBvh(back) == written, "formatting the re-read clip differs");
  return 0;
}
