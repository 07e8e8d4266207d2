# libsim: event-driven simulation (issue 4) and rendering of synthetic frames (issue 5).
add_library(shakelab_sim
  # --- simulator (issue 4)
  src/collision.cpp
  src/dynamics.cpp
  src/event_queue.cpp
  src/fluid.cpp
  src/observables.cpp
  src/scene.cpp
  src/simulation.cpp
  src/run.cpp
  src/run_file.cpp
  src/pairing.cpp
  # --- renderer (issue 5): reads simulation files, draws camera-like frames
  src/render.cpp
  src/sim_file.cpp
  # --- temporal-symmetry truth from particles (issue 16)
  src/particle_symmetry.cpp
  # --- parameter sweeps and the phase diagram's data (issue 12)
  src/sweep.cpp
  src/sweep_task.cpp
  src/sweep_merge.cpp
)
add_library(shakelab::sim ALIAS shakelab_sim)
target_include_directories(shakelab_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(shakelab_sim PUBLIC cxx_std_20)
target_compile_options(shakelab_sim PRIVATE ${SHAKELAB_WARNINGS})
target_link_libraries(shakelab_sim PUBLIC shakelab::vision Eigen3::Eigen tomlplusplus::tomlplusplus)
