shakelab_add_test(vision_unit_tests
  SOURCES base_test.cpp binarize_test.cpp frame_source_test.cpp profile_test.cpp profile_io_test.cpp base_motion_test.cpp
          frame_sink_test.cpp media_test.cpp anp_channel_test.cpp
  LIBS shakelab::vision opencv_imgcodecs opencv_videoio)
shakelab_add_test(vision_cli_tests
  SOURCES cli_test.cpp metadata_cli_test.cpp
  LIBS shakelab::vision opencv_imgcodecs)
shakelab_add_test(vision_symmetry_tests
  SOURCES symmetry_test.cpp symmetry_io_test.cpp drive_frequency_test.cpp
  LIBS shakelab::vision)
shakelab_add_test(vision_patterns_tests
  SOURCES patterns_test.cpp
  LIBS shakelab::vision)
