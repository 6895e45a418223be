#pragma once

// Each cli/<name>.cpp defines one subcommand and registers it with a file-scope
//   const silk::cli::Registration kReg{"name", "one-line summary", &Run};
// main.cpp dispatches `silk name ARGS...` to Run(args) where args excludes "silk name".
// Run returns the exit code; a silk::Error (or any std::exception) escaping Run is printed as
// one line "silk name: error: ..." on stderr with exit code 1.

#include <boost/program_options.hpp>
#include <string>
#include <vector>

namespace silk::cli {

using Args = std::vector<std::string>;
using RunFn = int (*)(const Args& args);

struct Registration {
  Registration(const char* name, const char* summary, RunFn run);
};

// Parses `args` with `options` (and positional names) and handles --help: prints
// "usage: silk <command> <usage>", the description and the options to stdout and returns
// false (the caller then exits 0). Throws silk::Error on unknown or malformed options.
bool ParseOrHelp(const Args& args, const std::string& command, const std::string& usage,
                 const std::string& description,
                 const boost::program_options::options_description& options,
                 const boost::program_options::positional_options_description& positional,
                 boost::program_options::variables_map& vm);

// Throws silk::Error "--OPTION 'VALUE': expected a, b or c" unless `value` is one of `choices`
// (named in the message in the order given).
void CheckChoice(const std::string& option, const std::string& value,
                 const std::vector<std::string>& choices);

// Adds --gemm auto|clblast|cpu (the GEMM backend, lib/compute/gemm.h) to `options`. ParseOrHelp
// applies it: the value replaces env SILK_GEMM for this process, which every runtime reads.
void AddGemmOption(boost::program_options::options_description& options);

// What a command that writes clips writes (silk fill, silk retarget): BVH or a feature stream.
enum class ClipFormat { kBvh, kFeat };
// --output-format bvh|feat; throws silk::Error for another word.
ClipFormat ParseClipFormat(const std::string& text);
// -o's suffix decides (.bvh: BVH, anything else: a feature stream); stdout gets the input's
// format; --output-format overrides both but must not contradict a .bvh or .feat suffix.
ClipFormat OutputClipFormat(const std::string& output, const std::string& format_option,
                            ClipFormat input);

}  // namespace silk::cli
