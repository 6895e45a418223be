// libFuzzer target: the parsers of command-line values. The first byte picks the parser, the
// rest is the text: --gap (ParseGap, then ValidateGaps against a 300-frame clip), --ik,
// --ik-chains (on a small biped), --forward, --subjects, --pose-space, --velocity, --fill.
// Each either returns or throws silk::Error with a one-line message.

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "dataio/feature_stream.h"
#include "dataio/ik.h"
#include "lib/util/error.h"
#include "lib/windows/gaps.h"
#include "lib/windows/layout.h"
#include "lib/windows/subjects.h"
#include "tests/fuzz/fuzz_check.h"

namespace {

silk::Skeleton Biped() {
  silk::Skeleton s;
  const char* names[] = {"Hips",       "LeftUpLeg", "LeftLeg",  "LeftFoot",
                         "RightUpLeg", "RightLeg",  "RightFoot"};
  const int parents[] = {-1, 0, 1, 2, 0, 4, 5};
  for (int j = 0; j < 7; ++j) {
    silk::Joint joint;
    joint.name = names[j];
    joint.parent = parents[j];
    joint.offset = Eigen::Vector3d(j == 0 ? 0 : 10, j == 0 ? 90 : -40, 0);
    joint.channels = {{true, 2}, {true, 1}, {true, 0}};
    s.joints.push_back(joint);
  }
  return s;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const std::string text(reinterpret_cast<const char*>(data) + 1, size - 1);
  static const silk::Skeleton biped = Biped();
  try {
    switch (data[0] % 8) {
      case 0: {
        // Several gaps, separated by spaces, as several --gap options.
        std::vector<silk::Gap> gaps;
        size_t begin = 0;
        while (begin <= text.size()) {
          const size_t end = std::min(text.find(' ', begin), text.size());
          gaps.push_back(silk::ParseGap(text.substr(begin, end - begin)));
          begin = end + 1;
        }
        const std::vector<silk::Gap> valid = silk::ValidateGaps(gaps, 300);
        for (const silk::Gap& g : valid) {
          silk::fuzz::Check(g.a >= 9 && g.b < 300 && g.b > g.a + 1, silk::GapName(g));
        }
        break;
      }
      case 1:
        silk::ParseIkMode(text);
        break;
      case 2:
        silk::ParseIkChains(biped, text);
        break;
      case 3: {
        silk::FeatureRig rig;
        rig.forward = silk::ParseForwardAxis(text);
        silk::fuzz::Check(rig.forward.axis >= 0 && rig.forward.axis <= 2, text);
        break;
      }
      case 4:
        silk::ParseSubjectList(text);
        break;
      case 5:
        silk::ParsePoseSpace(text);
        break;
      case 6:
        silk::ParseVelocityMode(text);
        break;
      default:
        silk::ParseMissingFill(text);
        break;
    }
  } catch (const silk::Error& e) {
    silk::fuzz::Check(*e.what() != '\0', "an empty error message");
  }
  return 0;
}
