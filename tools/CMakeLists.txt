add_executable(shakelab
  main.cpp
  common.cpp
  # libvision commands
  cmd_info.cpp
  cmd_base.cpp
  cmd_binarize.cpp
  cmd_profile.cpp
  cmd_synth_bed.cpp
  cmd_symmetry.cpp
  # libpiv commands
  cmd_piv.cpp
  cmd_piv_synth.cpp
  cmd_piv_eval.cpp
  piv_picture.cpp
  piv_auto_mask.cpp
  # libsim commands
  cmd_simulate.cpp
  cmd_segregation.cpp
  cmd_render.cpp
  cmd_compare.cpp
)
target_compile_options(shakelab PRIVATE ${SHAKELAB_WARNINGS})
target_link_libraries(shakelab PRIVATE
  shakelab::vision shakelab::piv shakelab::sim CLI11::CLI11 opencv_imgproc opencv_imgcodecs)
# Put the binary at the top of the build tree: build/release/shakelab.
set_target_properties(shakelab PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
