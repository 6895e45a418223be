#include "lib/util/build_info.h"

// SILK_VERSION_TEXT: project(VERSION) of CMakeLists.txt (lib/util/CMakeLists.txt). The commit
// is defined apart, in the generated git_commit.cpp (cmake/build_info_library.cmake).

namespace silk {

const char* SilkVersion() { return SILK_VERSION_TEXT; }

std::string SilkVersionString() {
  return std::string(SilkVersion()) + " (commit " + SilkGitCommit() + ")";
}

}  // namespace silk
