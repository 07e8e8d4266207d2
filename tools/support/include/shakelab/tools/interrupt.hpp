#pragma once
// Cooperative interruption: tools install the handler once; long loops poll
// interrupt_requested() at safe points and stop cleanly, keeping what was done.
namespace shakelab::tools {

// Installs SIGINT/SIGTERM handlers that set a flag (a second signal exits at once).
void install_interrupt_handler();
bool interrupt_requested();
// Throws shakelab::Interrupted if a signal arrived.
void throw_if_interrupted();
// For tests: raise or clear the flag.
void set_interrupt_flag(bool value);

}  // namespace shakelab::tools
