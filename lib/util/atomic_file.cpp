#include "lib/util/atomic_file.h"

#include <dirent.h>
#include <fcntl.h>
#include <limits.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>
#include <vector>

#include "lib/util/error.h"

namespace silk {

namespace {

bool WriteAll(int fd, const char* data, size_t size) {
  while (size > 0) {
    ssize_t n = ::write(fd, data, size);
    if (n < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    data += n;
    size -= static_cast<size_t>(n);
  }
  return true;
}

// ---- Files the signal handler removes (temporaries, lock files); fixed slots, lock-free ----

constexpr int kTemporarySlots = 8;
struct TemporarySlot {
  std::atomic<bool> taken{false};
  std::atomic<bool> live{false};  // path is complete and the file may exist
  char path[PATH_MAX + 32];
};
TemporarySlot g_temporaries[kTemporarySlots];
char g_label[256] = "silk";
volatile sig_atomic_t g_quiet = 0;  // QuietInterruptions

// Blocks the cleanup signals of the calling thread while it lives.
class BlockCleanupSignals {
 public:
  BlockCleanupSignals() {
    sigset_t set;
    sigemptyset(&set);
    for (int s : {SIGINT, SIGTERM, SIGHUP}) sigaddset(&set, s);
    pthread_sigmask(SIG_BLOCK, &set, &old_);
  }
  ~BlockCleanupSignals() { pthread_sigmask(SIG_SETMASK, &old_, nullptr); }

 private:
  sigset_t old_;
};

// Registers `path` for removal by the signal handler; the slot, or -1 if all 8 are taken (not
// in silk: that file is then not removed on a signal).
int RegisterForCleanup(const std::string& path) {
  if (path.size() >= sizeof(g_temporaries[0].path)) return -1;
  for (int i = 0; i < kTemporarySlots; ++i) {
    bool expected = false;
    if (g_temporaries[i].taken.compare_exchange_strong(expected, true)) {
      std::memcpy(g_temporaries[i].path, path.c_str(), path.size() + 1);
      g_temporaries[i].live = true;
      return i;
    }
  }
  return -1;
}

// Creates the temporary for `path` and registers it; -1 and errno on failure. Signals are
// blocked between creation and registration, so a signal never leaves an unregistered file.
int CreateTemporary(const std::string& path, std::string* temporary, int* slot) {
  *temporary = path + "." + std::to_string(::getpid()) + ".XXXXXX.tmp";
  if (temporary->size() >= PATH_MAX) {
    errno = ENAMETOOLONG;
    return -1;
  }
  BlockCleanupSignals blocked;
  const int fd = ::mkstemps(temporary->data(), 4);
  if (fd < 0) return -1;
  *slot = RegisterForCleanup(*temporary);
  return fd;
}

void ReleaseTemporary(int slot) {
  if (slot < 0) return;
  g_temporaries[slot].live = false;
  g_temporaries[slot].taken = false;
}

void WriteStderr(const char* text) {
  ssize_t ignored = ::write(STDERR_FILENO, text, std::strlen(text));
  (void)ignored;
}

extern "C" void CleanupAndExit(int signal_number) {
  for (TemporarySlot& slot : g_temporaries) {
    if (slot.live) ::unlink(slot.path);
  }
  const char* name = signal_number == SIGINT    ? "SIGINT"
                     : signal_number == SIGTERM ? "SIGTERM"
                                                : "SIGHUP";
  if (!g_quiet) {
    WriteStderr(g_label);
    WriteStderr(": error: interrupted by ");
    WriteStderr(name);
    WriteStderr(" before finishing; temporary files removed\n");
  }
  ::_exit(128 + signal_number);
}

// Follows `path` while it is a symlink (a dangling one included) to the name to replace.
std::string ResolveSymlinks(const std::string& path) {
  std::string current = path;
  for (int hops = 0; hops < 40; ++hops) {
    struct stat st;
    if (::lstat(current.c_str(), &st) != 0 || !S_ISLNK(st.st_mode)) return current;
    std::string target(PATH_MAX, '\0');
    const ssize_t n = ::readlink(current.c_str(), target.data(), target.size());
    if (n < 0 || n >= static_cast<ssize_t>(target.size())) return current;
    target.resize(static_cast<size_t>(n));
    if (!target.empty() && target[0] != '/') {
      const size_t slash = current.rfind('/');
      if (slash != std::string::npos) target = current.substr(0, slash + 1) + target;
    }
    current = target;
  }
  throw Error("cannot write " + path + ": too many levels of symbolic links");
}

// A FIFO, a character or block device, a socket: written in place, no temporary.
void WriteInPlace(const std::string& path, const std::string& bytes) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CLOEXEC);
  if (fd < 0) throw Error("cannot open " + path + " for writing: " + std::strerror(errno));
  const bool ok = WriteAll(fd, bytes.data(), bytes.size());
  const int saved = errno;
  const bool closed = ::close(fd) == 0;
  if (!ok || !closed) {
    throw Error("cannot write " + path + ": " + std::strerror(ok ? errno : saved));
  }
}

// "NAME.PID.XXXXXX.tmp": true and the pid if `entry` is a temporary of ours for `name` (any
// name if empty).
bool ParseTemporaryName(const std::string& entry, const std::string& name, long* pid) {
  const std::string suffix = ".tmp";
  if (entry.size() < suffix.size() + 8 ||
      entry.compare(entry.size() - suffix.size(), suffix.size(), suffix) != 0) {
    return false;
  }
  const size_t random_begin = entry.size() - suffix.size() - 6;
  if (entry[random_begin - 1] != '.') return false;
  for (size_t i = random_begin; i < random_begin + 6; ++i) {
    const char c = entry[i];
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z'))) return false;
  }
  const size_t pid_end = random_begin - 1;
  size_t pid_begin = pid_end;
  while (pid_begin > 0 && entry[pid_begin - 1] >= '0' && entry[pid_begin - 1] <= '9') --pid_begin;
  if (pid_begin == pid_end || pid_end - pid_begin > 9 || pid_begin < 2 ||
      entry[pid_begin - 1] != '.') {
    return false;
  }
  const std::string target = entry.substr(0, pid_begin - 1);
  if (!name.empty() && target != name) return false;
  *pid = std::strtol(entry.c_str() + pid_begin, nullptr, 10);
  return *pid > 0;
}

}  // namespace

void WriteFileAtomically(const std::string& requested, const std::string& bytes) {
  if (requested == "-") {
    if (!WriteAll(STDOUT_FILENO, bytes.data(), bytes.size()))
      throw Error("cannot write to standard output: " + std::string(std::strerror(errno)));
    return;
  }
  // What the name leads to (links followed): a FIFO, a device, /dev/stdout onto a pipe are
  // written in place through the name itself.
  struct stat st;
  if (::stat(requested.c_str(), &st) == 0) {
    if (S_ISDIR(st.st_mode)) throw Error("cannot write " + requested + ": it is a directory");
    if (!S_ISREG(st.st_mode)) return WriteInPlace(requested, bytes);
  }
  // A symlink stays a symlink: the file it leads to (or would, if dangling) is replaced.
  const std::string path = ResolveSymlinks(requested);
  const size_t slash = path.rfind('/');
  SweepStaleTemporaries(slash == std::string::npos ? "." : path.substr(0, slash + 1),
                        slash == std::string::npos ? path : path.substr(slash + 1));
  std::string templ;
  int slot = -1;
  const int fd = CreateTemporary(path, &templ, &slot);
  if (fd < 0) throw Error("cannot create " + requested + ": " + std::strerror(errno));
  bool ok = WriteAll(fd, bytes.data(), bytes.size()) && ::fsync(fd) == 0;
  int saved = errno;
  ok = (::close(fd) == 0) && ok;
  if (!ok || ::chmod(templ.c_str(), 0644) != 0 || std::rename(templ.c_str(), path.c_str()) != 0) {
    if (errno == 0) errno = saved;
    std::string why = std::strerror(errno ? errno : saved);
    ::unlink(templ.c_str());
    ReleaseTemporary(slot);
    throw Error("cannot write " + requested + ": " + why);
  }
  ReleaseTemporary(slot);
}

std::string ReadWholeFile(const std::string& path) {
  std::ifstream file;
  if (path != "-") {
    file.open(path, std::ios::binary);
    if (!file) throw Error("cannot open " + path + ": " + std::strerror(errno));
  }
  std::istream& in = path == "-" ? std::cin : file;
  // Whole chunks, not a character at a time: LaFAN1's takes are 3-5 MB each, and an
  // istreambuf_iterator copy was a sixth of `silk eval`'s time under AddressSanitizer.
  std::string bytes;
  std::vector<char> chunk(1 << 16);
  while (in.read(chunk.data(), static_cast<std::streamsize>(chunk.size())) || in.gcount() > 0)
    bytes.append(chunk.data(), static_cast<size_t>(in.gcount()));
  if (in.bad()) throw Error("cannot read " + path);
  return bytes;
}

int SweepStaleTemporaries(const std::string& folder, const std::string& name) {
  DIR* dir = ::opendir(folder.empty() ? "." : folder.c_str());
  if (dir == nullptr) return 0;
  std::string prefix = folder.empty() ? "" : folder;
  if (!prefix.empty() && prefix.back() != '/') prefix += '/';
  int removed = 0;
  while (const dirent* entry = ::readdir(dir)) {
    long pid = 0;
    if (!ParseTemporaryName(entry->d_name, name, &pid)) continue;
    if (::kill(static_cast<pid_t>(pid), 0) == 0 || errno != ESRCH) continue;  // still running
    if (::unlink((prefix + entry->d_name).c_str()) == 0) ++removed;
  }
  ::closedir(dir);
  return removed;
}

void QuietInterruptions() { g_quiet = 1; }

void InstallTemporaryCleanup(const std::string& label) {
  std::snprintf(g_label, sizeof g_label, "%s", label.c_str());
  struct sigaction action;
  std::memset(&action, 0, sizeof action);
  action.sa_handler = CleanupAndExit;
  sigemptyset(&action.sa_mask);
  for (int s : {SIGINT, SIGTERM, SIGHUP}) sigaddset(&action.sa_mask, s);
  for (int s : {SIGINT, SIGTERM, SIGHUP}) ::sigaction(s, &action, nullptr);
}

OutputLock::OutputLock(const std::string& path) : lock_path_(path + ".lock") {
  // The lock file is removed when released; so after locking, check that the name still
  // refers to the file we locked (another process may have removed it meanwhile).
  for (int attempt = 0; attempt < 100; ++attempt) {
    const int fd = ::open(lock_path_.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd < 0) throw Error("cannot create the lock " + lock_path_ + ": " + std::strerror(errno));
    if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
      const int saved = errno;
      ::close(fd);
      if (saved == EWOULDBLOCK) {
        throw Error(path + " is being written by another process (it holds " + lock_path_ +
                    "): wait for it to finish, or choose another output");
      }
      throw Error("cannot lock " + lock_path_ + ": " + std::strerror(saved));
    }
    struct stat locked, named;
    if (::fstat(fd, &locked) == 0 && ::stat(lock_path_.c_str(), &named) == 0 &&
        locked.st_dev == named.st_dev && locked.st_ino == named.st_ino) {
      fd_ = fd;
      {
        BlockCleanupSignals blocked;
        cleanup_slot_ = RegisterForCleanup(lock_path_);
      }
      const std::string pid = std::to_string(::getpid()) + "\n";
      if (::ftruncate(fd, 0) == 0) WriteAll(fd, pid.data(), pid.size());
      return;
    }
    ::close(fd);
  }
  throw Error("cannot lock " + lock_path_ + ": it keeps being replaced");
}

OutputLock::~OutputLock() {
  if (fd_ < 0) return;
  ::unlink(lock_path_.c_str());
  ReleaseTemporary(cleanup_slot_);
  ::close(fd_);
}

}  // namespace silk
