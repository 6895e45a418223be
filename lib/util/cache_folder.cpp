#include "lib/util/cache_folder.h"

#include <cstdlib>

namespace silk {

std::string EnvOrEmpty(const char* name) {
  const char* value = std::getenv(name);
  return value ? value : "";
}

std::string SilkCacheFolder() {
  std::string base = EnvOrEmpty("XDG_CACHE_HOME");
  if (base.empty()) {
    const std::string home = EnvOrEmpty("HOME");
    if (home.empty()) return "";
    base = home + "/.cache";
  }
  return base + "/silk";
}

}  // namespace silk
