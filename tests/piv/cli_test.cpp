// End-to-end tests of shakelab piv, piv-synth and piv-eval (tools/cmd_piv*.cpp).
#include <gtest/gtest.h>

#include "test_support.hpp"

TEST(PivCli, Placeholder) { SUCCEED(); }
