add_executable(shakelab
  main.cpp
  common.cpp
  # libvision commands
  cmd_info.cpp
  cmd_binarize.cpp
  cmd_profile.cpp
  cmd_synth_bed.cpp
  # renderer commands
  cmd_render.cpp
  cmd_compare.cpp
)
target_compile_options(shakelab PRIVATE ${SHAKELAB_WARNINGS})
target_link_libraries(shakelab PRIVATE shakelab::vision CLI11::CLI11 opencv_imgproc)
# renderer commands
target_link_libraries(shakelab PRIVATE shakelab::sim_render)
# Put the binary at the top of the build tree: build/release/shakelab.
set_target_properties(shakelab PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
