# libsim: event-driven simulation (issue 4) and rendering of synthetic frames (issue 5).
# The simulator's sources and the renderer's sources are listed in separate blocks.

# --- renderer (issue 5) ------------------------------------------------------
# Reads simulation files (the contract layout) and draws camera-like frames. A
# separate target for now, depending only on libvision; to be merged with the
# simulator target.
add_library(shakelab_sim_render
  src/render.cpp
  src/sim_file.cpp
)
add_library(shakelab::sim_render ALIAS shakelab_sim_render)
target_include_directories(shakelab_sim_render PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(shakelab_sim_render PUBLIC cxx_std_20)
target_compile_options(shakelab_sim_render PRIVATE ${SHAKELAB_WARNINGS})
target_link_libraries(shakelab_sim_render PUBLIC shakelab::vision)
# --- end renderer (issue 5) --------------------------------------------------
