#pragma once

// Running the silk executable through real shell pipes, for the cli_ tests.

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>  // environ (_GNU_SOURCE)

#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "lib/util/atomic_file.h"

namespace silk::test {

struct ShellResult {
  int exit_code = -1;
  std::string out, err;
};

// The executable under test: $SILK_UNDER_TEST if set (e.g. an older build, to see a test
// fail before a fix), else the one this build made.
inline std::string SilkExecutable() {
  const char* other = std::getenv("SILK_UNDER_TEST");
  return other != nullptr && *other != '\0' ? other : SILK_EXECUTABLE;
}

// bash -o pipefail -c LINE with $SILK set to the executable under test; stdout is captured,
// stderr goes through the file `stderr_path` (one per test binary and process).
inline ShellResult RunShell(const std::string& line, const std::string& stderr_path) {
  const std::string command =
      "SILK='" + SilkExecutable() + "' bash -o pipefail -c '" + line + "' 2>" + stderr_path;
  ShellResult r;
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return r;
  char buffer[65536];
  size_t n;
  while ((n = fread(buffer, 1, sizeof buffer, pipe)) > 0) r.out.append(buffer, n);
  const int status = pclose(pipe);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.err = ReadWholeFile(stderr_path);
  return r;
}

// Starts the executable under test with `args` (no shell), stdout and stderr to the files
// `out_path` and `err_path`; returns its pid (for kill and WaitExitCode), -1 on failure.
inline pid_t SpawnSilk(const std::vector<std::string>& args, const std::string& out_path,
                       const std::string& err_path) {
  const std::string silk = SilkExecutable();
  std::vector<char*> argv{const_cast<char*>(silk.c_str())};
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC,
                                   0644);
  posix_spawn_file_actions_addopen(&actions, 2, err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC,
                                   0644);
  pid_t pid = -1;
  if (posix_spawn(&pid, silk.c_str(), &actions, nullptr, argv.data(), environ) != 0) pid = -1;
  posix_spawn_file_actions_destroy(&actions);
  return pid;
}

// The line a process prints before anything else when it compiles OpenCL kernels (a cold kernel
// cache: lib/compute/program_cache.cpp).
inline constexpr char kCompileNotice[] = "silk: compiling OpenCL kernels for ";

// `line` for RunShell with each word "silk " (at the start, after a space or '(') replaced by
// "$SILK ", the executable under test.
inline std::string WithSilk(const std::string& line) {
  std::string script;
  for (size_t i = 0; i < line.size(); ++i) {
    if (line.compare(i, 5, "silk ") == 0 && (i == 0 || line[i - 1] == ' ' || line[i - 1] == '(')) {
      script += "\"$SILK\" ";
      i += 4;
    } else {
      script += line[i];
    }
  }
  return script;
}

// The lines of a command's stderr without the compile notice: what "one error line" counts,
// whatever the state of the kernel cache (a model run compiles the programs of its window
// length on first use).
inline int StderrLines(const std::string& err) {
  int n = 0;
  size_t start = 0;
  while (start < err.size()) {
    size_t end = err.find('\n', start);
    if (end == std::string::npos) end = err.size();
    if (err.compare(start, sizeof kCompileNotice - 1, kCompileNotice) != 0) ++n;
    start = end + 1;
  }
  return n;
}

// The exit code of `pid` (128 + the signal if a signal ended it).
inline int WaitExitCode(pid_t pid) {
  int status = 0;
  if (waitpid(pid, &status, 0) != pid) return -1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

}  // namespace silk::test
