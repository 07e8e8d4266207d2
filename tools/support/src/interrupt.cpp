#include "shakelab/tools/interrupt.hpp"

#include <unistd.h>

#include <atomic>
#include <csignal>

#include "shakelab/vision/error.hpp"

namespace shakelab::tools {
namespace {
std::atomic<int> g_signals{0};

extern "C" void on_signal(int) {
  if (g_signals.fetch_add(1) >= 1) _exit(130);  // second Ctrl-C: leave now
  static const char kMsg[] = "\nshakelab: interrupt received, finishing cleanly (again to abort)\n";
  [[maybe_unused]] auto n = write(2, kMsg, sizeof kMsg - 1);
}
}  // namespace

void install_interrupt_handler() {
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
}
bool interrupt_requested() { return g_signals.load(std::memory_order_relaxed) > 0; }
void throw_if_interrupted() {
  if (interrupt_requested()) throw Interrupted();
}
void set_interrupt_flag(bool value) { g_signals.store(value ? 1 : 0); }

}  // namespace shakelab::tools
