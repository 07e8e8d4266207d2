#pragma once
// Error handling shared by every shakelab library (shakelab::core).
//
// Three kinds of failure, three mechanisms:
//  * programmer mistakes (broken preconditions) are SHAKELAB_ASSERT, compiled out
//    of release builds (NDEBUG);
//  * bad input, configuration or I/O throw shakelab::Error, whose message names the
//    file, option or value and what was expected;
//  * expected numerical outcomes (no correlation peak, no root) are data: flags in
//    the result, never exceptions.
#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>

namespace shakelab {

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Raised when the user interrupts a long run (SIGINT/SIGTERM); tools catch it to
// keep what was done (see interrupt.hpp).
class Interrupted : public Error {
 public:
  Interrupted() : Error("interrupted by signal") {}
};

namespace detail {
[[noreturn]] inline void assert_fail(const char* expr, const char* file, int line) {
  std::fprintf(stderr, "shakelab: internal error: assertion '%s' failed at %s:%d\n", expr,
               file, line);
  std::abort();
}
}  // namespace detail
}  // namespace shakelab

#ifdef NDEBUG
#define SHAKELAB_ASSERT(cond) ((void)0)
#else
#define SHAKELAB_ASSERT(cond) \
  ((cond) ? (void)0 : ::shakelab::detail::assert_fail(#cond, __FILE__, __LINE__))
#endif
