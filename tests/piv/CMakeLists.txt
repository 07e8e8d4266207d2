shakelab_add_test(piv_unit_tests
  SOURCES correlator_test.cpp analysis_test.cpp field_test.cpp field_io_test.cpp evaluate_test.cpp
    pair_pipeline_test.cpp
  LIBS shakelab::piv opencv_imgcodecs)
shakelab_add_test(piv_cli_tests
  SOURCES cli_test.cpp
  LIBS shakelab::piv opencv_imgcodecs)
# PIV and symmetry planning FFTs on two threads (the core's planner lock).
shakelab_add_test(piv_planner_thread_tests
  SOURCES planner_thread_test.cpp
  LIBS shakelab::piv Threads::Threads)
# --- robust validation, image-matching check, real pairs (issue 13)
shakelab_add_test(piv_validation_tests
  SOURCES validation_test.cpp
  LIBS shakelab::piv opencv_imgcodecs)
