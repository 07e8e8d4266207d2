shakelab_add_test(core_tests
  SOURCES fft_test.cpp
  LIBS shakelab::core Threads::Threads)
