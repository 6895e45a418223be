#pragma once

// What built this silk: the version of project(VERSION) in CMakeLists.txt and the git commit
// of the source tree when this program was last linked (docs/building.md, "Version").
// `silk --version` prints them, and every model file written records them (docs/model-file.md).

#include <string>

namespace silk {

// "0.1.0".
const char* SilkVersion();
// The commit's 12-digit abbreviated hash, with "-dirty" when tracked files differed from it
// at the build that linked this program; "unknown" when the sources were not a git checkout
// (e.g. a tarball). A commit alone does not relink a program (cmake/build_info_library.cmake).
const char* SilkGitCommit();
// "0.1.0 (commit 0123456789ab)", "0.1.0 (commit 0123456789ab-dirty)" or "0.1.0 (commit
// unknown)".
std::string SilkVersionString();

}  // namespace silk
