// The output format of the commands that write clips (cli/command.h).

#include "cli/command.h"
#include "lib/util/error.h"
#include "lib/util/text.h"

namespace silk::cli {

ClipFormat ParseClipFormat(const std::string& text) {
  if (text == "bvh") return ClipFormat::kBvh;
  if (text == "feat") return ClipFormat::kFeat;
  throw Error("--output-format '" + text + "': expected bvh or feat");
}

ClipFormat OutputClipFormat(const std::string& output, const std::string& format_option,
                            ClipFormat input) {
  const std::string lower = Lower(output);
  if (!format_option.empty()) {
    const ClipFormat format = ParseClipFormat(format_option);
    if ((format == ClipFormat::kFeat && EndsWith(lower, ".bvh")) ||
        (format == ClipFormat::kBvh && EndsWith(lower, ".feat"))) {
      throw Error("--output-format " + format_option + " contradicts the suffix of -o " + output);
    }
    return format;
  }
  if (output == "-") return input;
  return EndsWith(lower, ".bvh") ? ClipFormat::kBvh : ClipFormat::kFeat;
}

}  // namespace silk::cli
