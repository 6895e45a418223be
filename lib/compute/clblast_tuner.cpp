#include "lib/compute/clblast_tuner.h"

#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <iostream>
#include <regex>
#include <sstream>

#include "lib/util/error.h"

namespace silk::cl::tuner {

namespace {

using Clock = std::chrono::steady_clock;

std::vector<std::string> SplitWords(const std::string& text) {
  std::stringstream in(text);
  std::vector<std::string> words;
  std::string w;
  while (in >> w) words.push_back(w);
  return words;
}

}  // namespace

// Parses one line of a CLBlast tuner's table. `names` is the latest "Parameters explored:" list.
void ParseTunerLine(const std::string& raw, std::vector<std::string>& names, TunerBest& best,
                    const std::string& label) {
  static const std::regex ansi("\x1b\\[[0-9;]*m");
  const std::string line = std::regex_replace(raw, ansi, "");
  const std::string explored = "Parameters explored:";
  if (const size_t at = line.find(explored); at != std::string::npos) {
    names = SplitWords(line.substr(at + explored.size()));
    return;
  }
  if (line.empty() || line[0] != '|' || line.find("results match") == std::string::npos) return;
  std::vector<std::string> fields;
  std::stringstream in(line);
  std::string field;
  while (std::getline(in, field, '|')) fields.push_back(field);
  // | ID | total | param | local | global | compiles | time | GFLOPS | status |
  if (fields.size() < 10) return;
  const std::vector<std::string> values = SplitWords(fields[3]);
  if (values.size() != names.size() || names.empty()) return;
  double gflops = 0;
  try {
    gflops = std::stod(fields[8]);
  } catch (const std::exception&) {
    return;
  }
  ++best.configurations;
  if (gflops <= best.gflops) return;
  best.gflops = gflops;
  best.parameters.clear();
  for (size_t i = 0; i < names.size(); ++i) best.parameters[names[i]] = std::stoul(values[i]);
  std::cerr << "silk tune: " << label << ": " << gflops << " GFLOP/s (configuration "
            << SplitWords(fields[1]).at(0) << ")\n";
}

// Runs `tuner args...` in `folder` (the tuners write JSON files into the current folder) until
// it exits or `seconds` pass, then stops it. stdbuf makes its table line-buffered, so that the
// rows measured before a stop are seen.
TunerBest RunTuner(const std::string& tuner, const std::vector<std::string>& args,
                   const std::string& folder, double seconds, const std::string& label) {
  int pipe_fds[2];
  if (pipe(pipe_fds) != 0) throw Error("pipe failed");
  const pid_t pid = fork();
  if (pid < 0) throw Error("fork failed");
  if (pid == 0) {
    dup2(pipe_fds[1], STDOUT_FILENO);
    dup2(pipe_fds[1], STDERR_FILENO);
    close(pipe_fds[0]);
    close(pipe_fds[1]);
    if (chdir(folder.c_str()) != 0) _exit(126);
    std::vector<std::string> words = {"stdbuf", "-oL", tuner};
    words.insert(words.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (std::string& w : words) argv.push_back(w.data());
    argv.push_back(nullptr);
    execvp("stdbuf", argv.data());
    execv(tuner.c_str(), argv.data() + 2);  // no stdbuf: the tuner alone
    _exit(127);
  }
  close(pipe_fds[1]);
  const auto deadline = Clock::now() + std::chrono::duration<double>(seconds);
  TunerBest best;
  std::vector<std::string> names;
  std::string pending;
  bool stopped = false;
  char buffer[4096];
  for (;;) {
    const double left = std::chrono::duration<double>(deadline - Clock::now()).count();
    if (left <= 0) {
      kill(pid, SIGTERM);
      stopped = true;
      break;
    }
    pollfd p{pipe_fds[0], POLLIN, 0};
    const int ready = poll(&p, 1, static_cast<int>(std::min(left * 1000.0, 1000.0)) + 1);
    if (ready <= 0) continue;
    const ssize_t got = read(pipe_fds[0], buffer, sizeof buffer);
    if (got <= 0) break;  // the tuner closed its output: it is done
    pending.append(buffer, static_cast<size_t>(got));
    for (size_t nl; (nl = pending.find('\n')) != std::string::npos; pending.erase(0, nl + 1))
      ParseTunerLine(pending.substr(0, nl), names, best, label);
  }
  close(pipe_fds[0]);
  int status = 0;
  waitpid(pid, &status, 0);
  best.finished = !stopped;
  if (!stopped && !(WIFEXITED(status) && WEXITSTATUS(status) == 0) && best.configurations == 0)
    throw Error(tuner + " failed (exit status " +
                std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) + ")");
  return best;
}

// The tuners' -platform and -device: indices in clGetPlatformIDs / clGetDeviceIDs order.
std::pair<int, int> TunerIndices(const DeviceInfo& chosen) {
  cl_platform_id current = nullptr;
  int platform_index = -1, device_index = 0;
  for (const DeviceInfo& d : ListDevices()) {
    if (d.platform != current) {
      current = d.platform;
      ++platform_index;
      device_index = 0;
    } else {
      ++device_index;
    }
    if (d.device == chosen.device) return {platform_index, device_index};
  }
  throw Error("the chosen device is not in the device list");
}

std::vector<std::string> ShapeArgs(const Shape3& s, int platform, int device, double fraction) {
  return {"-platform",  std::to_string(platform),
          "-device",    std::to_string(device),
          "-precision", "32",
          "-m",         std::to_string(s.m),
          "-n",         std::to_string(s.n),
          "-k",         std::to_string(s.k),
          "-fraction",  std::to_string(fraction),
          "-runs",      "2"};
}

}  // namespace silk::cl::tuner
