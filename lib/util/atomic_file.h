#pragma once

#include <string>

namespace silk {

// Writes `bytes` to `path` so that a reader sees either the old file or the complete new one:
// the data goes to a temporary file "PATH.PID.XXXXXX.tmp" in the same folder, is flushed with
// fsync, then renamed. Throws silk::Error on failure and leaves no temporary behind (also on
// SIGINT/SIGTERM/SIGHUP once InstallTemporaryCleanup ran; a kill -9 leaves one that the next
// write of the same path sweeps). path "-" writes to stdout. Special cases:
// - a symlink stays a symlink: the file it points to is replaced (links followed up to 40);
// - anything that is not a regular file or a directory (a character device, a FIFO, a socket)
//   is written in place, without a temporary, and write errors (ENOSPC) are reported;
// - a directory is refused.
void WriteFileAtomically(const std::string& path, const std::string& bytes);

// Whole file (or stdin for "-") as bytes; throws silk::Error naming the path on failure.
std::string ReadWholeFile(const std::string& path);

// Removes the temporaries "NAME.PID.XXXXXX.tmp" that WriteFileAtomically left in `folder` for
// target files NAME (all of them if `name` is empty) when process PID no longer runs (a
// kill -9, a power cut). Temporaries of live processes and every other file are kept. Returns
// how many were removed; errors are ignored (the sweep is best effort).
int SweepStaleTemporaries(const std::string& folder, const std::string& name = "");

// SIGINT, SIGTERM and SIGHUP then remove the temporaries being written, print
// "LABEL: error: interrupted by SIGNAL ..." on stderr and exit with 128 + the signal number.
// Code that wants to handle a signal itself (silk train's loop) installs its own handler and
// restores this one afterwards. The CLI calls it once at start.
void InstallTemporaryCleanup(const std::string& label);
// After the command's one error line (or a rank's exit because another rank printed it): a
// signal from then on still removes the temporaries and exits with 128 + the signal number,
// but prints nothing, so that mpirun's SIGTERM to a rank that is already exiting does not add
// a second error line.
void QuietInterruptions();

// An exclusive lock on "PATH.lock" (flock, released when the object dies or the process
// exits, even by kill -9), so that two processes do not write the same outputs at once.
// Throws silk::Error naming the lock file if another process holds it.
class OutputLock {
 public:
  explicit OutputLock(const std::string& path);
  ~OutputLock();
  OutputLock(const OutputLock&) = delete;
  OutputLock& operator=(const OutputLock&) = delete;
  const std::string& lock_path() const { return lock_path_; }

 private:
  std::string lock_path_;
  int fd_ = -1;
  int cleanup_slot_ = -1;  // the signal handler removes the lock file too
};

}  // namespace silk
