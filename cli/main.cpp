#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <exception>
#include <iostream>
#include <map>
#include <string>

#include "cli/command.h"
#include "lib/compute/device.h"
#include "lib/compute/program_cache.h"
#include "lib/util/atomic_file.h"
#include "lib/util/build_info.h"
#include "lib/util/error.h"

namespace silk::cli {

namespace {

struct Entry {
  std::string summary;
  RunFn run;
};

std::map<std::string, Entry>& Commands() {
  static std::map<std::string, Entry> commands;
  return commands;
}

void PrintUsage(std::ostream& out) {
  out << "usage: silk <command> [options]   (silk <command> --help for details)\n\n"
         "silk fills gaps in motion-capture clips (SILK, CVPR 2025). Commands:\n";
  for (const auto& [name, entry] : Commands()) {
    out << "  " << name << std::string(name.size() < 10 ? 10 - name.size() : 1, ' ')
        << entry.summary << "\n";
  }
  out << "silk --version (or silk version) prints the version and the git commit it was built "
         "from.\n";
}

}  // namespace

Registration::Registration(const char* name, const char* summary, RunFn run) {
  Commands()[name] = Entry{summary, run};
}

bool ParseOrHelp(const Args& args, const std::string& command, const std::string& usage,
                 const std::string& description,
                 const boost::program_options::options_description& options,
                 const boost::program_options::positional_options_description& positional,
                 boost::program_options::variables_map& vm) {
  namespace po = boost::program_options;
  po::options_description all(options);
  all.add_options()("help,h", "show this help and exit");
  try {
    po::store(po::command_line_parser(args).options(all).positional(positional).run(), vm);
    if (vm.count("help")) {
      std::cout << "usage: silk " << command << " " << usage << "\n\n"
                << description << "\n\n"
                << all << "\n";
      return false;
    }
    po::notify(vm);
  } catch (const po::error& e) {
    throw Error(std::string(e.what()) + " (see silk " + command + " --help)");
  }
  if (vm.count("gemm")) {
    const std::string gemm = vm["gemm"].as<std::string>();
    if (!silk::cl::IsGemmBackendChoice(gemm))
      throw Error("--gemm '" + gemm + "': expected auto, clblast or cpu");
    setenv("SILK_GEMM", gemm.c_str(), 1);
  }
  return true;
}

void CheckChoice(const std::string& option, const std::string& value,
                 const std::vector<std::string>& choices) {
  for (const std::string& choice : choices)
    if (value == choice) return;
  std::string expected;
  for (size_t i = 0; i < choices.size(); ++i)
    expected += (i == 0 ? "" : i + 1 == choices.size() ? " or " : ", ") + choices[i];
  throw Error("--" + option + " '" + value + "': expected " + expected);
}

void AddGemmOption(boost::program_options::options_description& options) {
  options.add_options()("gemm", boost::program_options::value<std::string>(),
                        "GEMM backend: auto (default; $SILK_GEMM, else as silk tune measured, "
                        "else cpu on CPU devices, clblast on GPUs), clblast or cpu");
}

}  // namespace silk::cli

int main(int argc, char** argv) {
  using silk::cli::Commands;
  if (argc < 2) {
    silk::cli::PrintUsage(std::cerr);
    return 2;
  }
  std::string name = argv[1];
  if (name == "--help" || name == "-h" || name == "help") {
    silk::cli::PrintUsage(std::cout);
    return 0;
  }
  if (name == "--version" || name == "version") {
    // "silk 0.1.0 (commit 0123456789ab)": project(VERSION) and the git commit built from.
    std::cout << "silk " << silk::SilkVersionString() << "\n";
    return 0;
  }
  auto it = Commands().find(name);
  if (it == Commands().end()) {
    std::cerr << "silk: error: unknown command '" << name << "' (see silk --help)\n";
    return 2;
  }
  silk::cli::Args args(argv + 2, argv + argc);
  // SIGINT/SIGTERM/SIGHUP: temporaries removed, one error line, exit 128 + signal
  // (docs/reliability.md).
  silk::InstallTemporaryCleanup("silk " + name);
  int status = 1;
  try {
    status = it->second.run(args);
  } catch (const std::exception& e) {
    std::cout.flush();
    // One line whatever user text the message echoes (names, options): newlines escaped. One
    // write, so that no other output (mpirun's notes about another rank) lands inside it.
    std::cerr << "silk " + name + ": error: " + silk::Printable(e.what()) + "\n";
  } catch (...) {
    std::cerr << "silk " << name << ": error: unknown failure\n";
  }
  // The command failed: its line is printed (here, by the command, or under mpirun by the rank
  // that failed first). A signal from now on, such as mpirun's SIGTERM to a rank that is
  // already exiting, must not add a second line.
  if (status != 0) silk::QuietInterruptions();
  // Programs this command compiled from source are written to the kernel cache by a detached
  // `silk save-kernels`, so that the next command starts without compiling.
  if (name != "save-kernels") {
    char self[4096];
    const ssize_t length = readlink("/proc/self/exe", self, sizeof self - 1);
    if (length > 0)
      silk::cl::SpawnBinaryCacheWriter(std::string(self, static_cast<size_t>(length)));
  }
  return status;
}
