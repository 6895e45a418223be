#pragma once

// Where silk keeps per-user caches (the CLBlast tuning cache, compiled kernel binaries).

#include <string>

namespace silk {

// The value of environment variable `name`, "" when unset.
std::string EnvOrEmpty(const char* name);

// $XDG_CACHE_HOME/silk, else $HOME/.cache/silk; "" when neither variable is set.
std::string SilkCacheFolder();

}  // namespace silk
