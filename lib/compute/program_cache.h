#pragma once

// Programs built from embedded cl_kernels/ files, specialised by prepended #defines, built once
// per (context, file, defines) per process and shared by everyone (thread-safe).
//
// Across processes, the device binary of every program built from source is kept in
// ProgramCacheFolder() under a hash of the device, its driver version, the defines and the
// source, and later processes build from it: a warm start compiles nothing. The binaries are
// written by a background process that SpawnBinaryCacheWriter starts at exit (asking PoCL for a
// binary compiles all of a program's kernels, which would more than double a cold first run).
// A file the driver refuses is rebuilt from source and replaced. The first build from source in
// a process says so on stderr in one line ("silk: compiling OpenCL kernels for DEVICE (first
// use; ...)").

#include <string>
#include <utility>
#include <vector>

#include "lib/compute/cl_runtime.h"

namespace silk::cl {

// The program for cl_kernels/<file> (e.g. "layernorm.cl") with `defines` prepended to its
// source (e.g. "#define TILE 16\n", or "" for none). Builds on first use; a failing build throws
// silk::Error naming the file with the compiler log. An unknown file throws too.
Program GetProgram(const Context& context, const std::string& file,
                   const std::string& defines = "");

// GetProgram + a kernel object for `kernel_name`, also cached. The returned Kernel shares its
// cl_kernel with every other caller of the same (context, file, defines, name): set all its
// arguments right before each enqueue (one host thread per context).
Kernel GetKernel(const Context& context, const std::string& file, const std::string& kernel_name,
                 const std::string& defines = "");

// $SILK_KERNEL_CACHE ("off": no cache), else $XDG_CACHE_HOME/silk/kernels, else
// $HOME/.cache/silk/kernels; empty when none is set.
std::string ProgramCacheFolder();

// Starts `executable save-kernels ...` (cli/save_kernels.cpp), detached, for the programs this
// process built from source and whose binaries are not cached yet; returns at once. A no-op
// when there are none or the cache is off. With env SILK_KERNEL_CACHE_WAIT=1 it waits for the
// writer to finish (scripts/setup's warm-up, tests).
void SpawnBinaryCacheWriter(const std::string& executable);

// Builds each (file, full program text) from source on `context` and writes its binary into
// ProgramCacheFolder(), unless a usable one is there already (what save-kernels runs).
void SaveProgramBinaries(const Context& context,
                         const std::vector<std::pair<std::string, std::string>>& programs);

// Number of programs built so far in this process (for tests of the cache).
int BuiltProgramCount();

}  // namespace silk::cl
