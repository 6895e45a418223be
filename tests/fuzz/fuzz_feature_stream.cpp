// libFuzzer target: the feature-stream reader. Any bytes either parse or throw silk::Error;
// what parses writes back to a stream that reads back the same, and feat2bvh's path (poses to
// BVH) either refuses with silk::Error or writes a BVH that the BVH reader accepts.

#include <cstddef>
#include <cstdint>
#include <string>

#include "dataio/bvh.h"
#include "dataio/error.h"
#include "dataio/feature_stream.h"
#include "dataio/reconstruct.h"
#include "tests/fuzz/fuzz_check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  silk::FeatureClip clip;
  try {
    clip = silk::ParseFeatureStream(bytes, "fuzz.feat");
  } catch (const silk::Error&) {
    return 0;
  }
  std::string written;
  try {
    written = silk::FormatFeatureStream(clip);
  } catch (const silk::Error& e) {
    SILK_FUZZ_CHECK(false, std::string("the writer refused an accepted stream: ") + e.what());
  }
  silk::FeatureClip back;
  try {
    back = silk::ParseFeatureStream(written, "rewritten.feat");
  } catch (const silk::Error& e) {
    SILK_FUZZ_CHECK(false, std::string("the reader refused the writer's stream: ") + e.what());
  }
  SILK_FUZZ_CHECK(back.header.skeleton == clip.header.skeleton, "skeleton changed");
  SILK_FUZZ_CHECK(back.poses == clip.poses, "poses changed by a float32 round trip");
  if (clip.poses.rows() == 0 || clip.poses.rows() > 64) return 0;  // keep each run fast
  std::string bvh;
  try {
    bvh = silk::FormatBvh(
        silk::MotionOfPoses(clip.poses, clip.header.skeleton, clip.header.frame_time));
  } catch (const silk::Error&) {
    return 0;  // refusing is fine (e.g. positions beyond float32 after FK)
  }
  try {
    silk::ParseBvh(bvh, "feat2bvh.bvh");
  } catch (const silk::Error& e) {
    SILK_FUZZ_CHECK(false, std::string("the BVH reader refused feat2bvh's output: ") + e.what());
  }
  return 0;
}
