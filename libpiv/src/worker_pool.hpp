#pragma once
// Internal to libpiv: the threads that share the work of one analysis step.
#include <functional>

namespace shakelab::piv::detail {

// Runs work(t) for every t in [0, threads): t = 0 on the calling thread, the others
// on parked threads of a process-wide pool (started on first use and kept: a movie
// ran ~16 short-lived std::threads per pair, each a clone, a fresh stack mapped and
// faulted in, and a join). Returns when all have returned; the first exception
// thrown by any is rethrown here. Safe to call from several threads at once; `work`
// must not itself call run_on_workers (no step does). threads <= 1: work(0) here.
void run_on_workers(int threads, const std::function<void(int)>& work);

}  // namespace shakelab::piv::detail
