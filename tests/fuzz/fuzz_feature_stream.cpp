// libFuzzer target: the feature-stream reader. Any bytes either parse or throw silk::Error;
// what parses writes back to a stream that reads back the same, and feat2bvh's path (poses to
// BVH) either refuses with silk::Error or writes a BVH that the BVH reader accepts.

#include "dataio/bvh.h"
#include "dataio/feature_stream.h"
#include "dataio/reconstruct.h"
#include "tests/fuzz/fuzz_check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace silk;
  const std::string bytes = fuzz::Bytes(data, size);
  FeatureClip clip;
  if (!fuzz::Accepts([&] { return ParseFeatureStream(bytes, "fuzz.feat"); }, &clip)) return 0;
  const std::string written = fuzz::MustSucceed("the writer refused an accepted stream",
                                                [&] { return FormatFeatureStream(clip); });
  const FeatureClip back = fuzz::MustSucceed("the reader refused the writer's stream", [&] {
    return ParseFeatureStream(written, "rewritten.feat");
  });
  fuzz::Check(back.header.skeleton == clip.header.skeleton, "skeleton changed");
  fuzz::Check(back.poses == clip.poses, "poses changed by a float32 round trip");
  if (clip.poses.rows() == 0 || clip.poses.rows() > 64) return 0;  // keep each run fast
  std::string bvh;
  // Refusing is fine (e.g. positions beyond float32 after FK); writing what the reader
  // refuses is not.
  if (!fuzz::Accepts(
          [&] {
            return FormatBvh(
                MotionOfPoses(clip.poses, clip.header.skeleton, clip.header.frame_time));
          },
          &bvh)) {
    return 0;
  }
  fuzz::MustSucceed("the BVH reader refused feat2bvh's output",
                    [&] { return ParseBvh(bvh, "feat2bvh.bvh"); });
  return 0;
}
