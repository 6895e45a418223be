#pragma once

namespace silk {

// The text of an embedded cl_kernels/ file (e.g. "layernorm.cl"), or nullptr if there is none.
// Generated at build time by scripts/embed_kernels.cmake.
const char* FindKernelSource(const char* file_name);

}  // namespace silk
