#pragma once

// SIGINT, SIGTERM and SIGUSR1 while the training loop runs (docs/training.md, "Stopping:
// SIGINT / SIGTERM / kill -9"): a signal only sets a flag, which the loop reads once a step, so
// that the run stops after its step with a validation, a log row and a checkpoint. SIGUSR1 is
// there for launchers that forward it (Open MPI's mpirun turns SIGINT/SIGTERM into a SIGTERM to
// the ranks followed by a SIGKILL after odls_base_sigkill_timeout, 1 s by default).

#include <atomic>

namespace silk {

class StopSignals {
 public:
  // Clears the flag and installs the handlers.
  StopSignals();
  // Restores the previous handlers.
  ~StopSignals();
  StopSignals(const StopSignals&) = delete;
  StopSignals& operator=(const StopSignals&) = delete;

  // Whether one of the signals came since the last StopSignals was made.
  static const std::atomic<bool>& requested();

 private:
  void (*old_int_)(int);
  void (*old_term_)(int);
  void (*old_usr1_)(int);
};

}  // namespace silk
