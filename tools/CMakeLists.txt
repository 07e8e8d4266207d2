# Tool-only helpers: input options, the frame loop, flag names, progress bar,
# interruption, plots and PIV pictures. Not part of any library.
add_library(shakelab_tools_support STATIC
  common.cpp
  frame_loop.cpp
  cli_names.cpp
  guard.cpp
  piv_picture.cpp
  support/src/interrupt.cpp
  support/src/plot.cpp
  support/src/progress.cpp
)
add_library(shakelab::tools_support ALIAS shakelab_tools_support)
target_include_directories(shakelab_tools_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/support/include
                                                  ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_options(shakelab_tools_support PRIVATE ${SHAKELAB_WARNINGS})
target_link_libraries(shakelab_tools_support PUBLIC
  shakelab::vision shakelab::piv shakelab::sim CLI11::CLI11 opencv_core opencv_imgproc)

# Every subcommand and the app that registers them (app.cpp), as a library so that
# the tests build the same CLI::App as the program (tests/tools/options_test.cpp).
add_library(shakelab_commands STATIC
  app.cpp
  # libvision commands
  cmd_info.cpp
  cmd_base.cpp
  cmd_binarize.cpp
  cmd_profile.cpp
  cmd_synth_bed.cpp
  cmd_symmetry.cpp
  cmd_patterns.cpp
  # libpiv commands
  cmd_piv.cpp
  cmd_piv_synth.cpp
  cmd_piv_eval.cpp
  piv_auto_mask.cpp
  # libsim commands
  cmd_simulate.cpp
  cmd_segregation.cpp
  cmd_render.cpp
  cmd_compare.cpp
  # parameter sweeps and the phase diagram (issue 12)
  cmd_sweep.cpp
  cmd_phase_diagram.cpp
)
add_library(shakelab::commands ALIAS shakelab_commands)
target_compile_options(shakelab_commands PRIVATE ${SHAKELAB_WARNINGS})
target_link_libraries(shakelab_commands PUBLIC shakelab::tools_support
  shakelab::vision shakelab::piv shakelab::sim CLI11::CLI11 opencv_core opencv_imgproc)

add_executable(shakelab main.cpp)
target_compile_options(shakelab PRIVATE ${SHAKELAB_WARNINGS})
target_link_libraries(shakelab PRIVATE shakelab::commands shakelab::tools_support
  shakelab::vision shakelab::piv shakelab::sim CLI11::CLI11 opencv_imgproc)
# Put the binary at the top of the build tree: build/release/shakelab.
set_target_properties(shakelab PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
