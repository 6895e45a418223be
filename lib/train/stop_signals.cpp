#include "lib/train/stop_signals.h"

#include <csignal>

namespace silk {
namespace {

std::atomic<bool> g_stop_requested{false};
extern "C" void RequestStop(int) { g_stop_requested = true; }

}  // namespace

StopSignals::StopSignals() {
  g_stop_requested = false;
  old_int_ = std::signal(SIGINT, RequestStop);
  old_term_ = std::signal(SIGTERM, RequestStop);
  old_usr1_ = std::signal(SIGUSR1, RequestStop);
}

StopSignals::~StopSignals() {
  std::signal(SIGINT, old_int_);
  std::signal(SIGTERM, old_term_);
  std::signal(SIGUSR1, old_usr1_);
}

const std::atomic<bool>& StopSignals::requested() { return g_stop_requested; }

}  // namespace silk
