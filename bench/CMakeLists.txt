# Benchmarks: separate binaries, never part of the test suite. Results go in
# docs/benchmarks.md with the command that produced them.
find_package(benchmark REQUIRED)

add_executable(vision_pipeline_bench vision_pipeline_bench.cpp)
target_link_libraries(vision_pipeline_bench PRIVATE shakelab::vision opencv_videoio)
# libpiv: speed against FFT-only time and the speed-vs-accuracy table/chart.
add_executable(piv_bench piv_bench.cpp)
target_compile_options(piv_bench PRIVATE ${SHAKELAB_WARNINGS})
target_link_libraries(piv_bench PRIVATE shakelab::piv shakelab::tools_support)
# libsim benchmarks
add_executable(sim_bench sim_bench.cpp)
target_compile_options(sim_bench PRIVATE ${SHAKELAB_WARNINGS})
target_link_libraries(sim_bench PRIVATE shakelab::sim benchmark::benchmark)
# Fixed-work driver with a final-state hash (same event sequence across builds).
add_executable(sim_event_hash sim_event_hash.cpp)
target_compile_options(sim_event_hash PRIVATE ${SHAKELAB_WARNINGS})
target_link_libraries(sim_event_hash PRIVATE shakelab::sim)
# Temporal symmetry (libvision/src/symmetry.cpp) vs the profile pipeline.
add_executable(symmetry_bench symmetry_bench.cpp)
target_compile_options(symmetry_bench PRIVATE ${SHAKELAB_WARNINGS})
target_link_libraries(symmetry_bench PRIVATE shakelab::vision)
# Which per-column signal agrees best with the particle truth (issue 16).
add_executable(symmetry_signals symmetry_signals.cpp)
target_compile_options(symmetry_signals PRIVATE ${SHAKELAB_WARNINGS})
target_link_libraries(symmetry_signals PRIVATE shakelab::vision)
# --- renderer benchmark (issue 5) --------------------------------------------
add_executable(render_bench render_bench.cpp)
target_compile_options(render_bench PRIVATE ${SHAKELAB_WARNINGS})
target_include_directories(render_bench PRIVATE ${CMAKE_SOURCE_DIR}/tests/sim)  # make_sim_file.hpp
target_link_libraries(render_bench PRIVATE shakelab::sim benchmark::benchmark)
# --- end renderer benchmark (issue 5) ----------------------------------------
# Long fidelity runs judged from the particles (issue 10, docs/fidelity.md).
add_executable(fidelity_probe fidelity_probe.cpp)
target_compile_options(fidelity_probe PRIVATE ${SHAKELAB_WARNINGS})
target_link_libraries(fidelity_probe PRIVATE shakelab::sim opencv_imgcodecs)
# Pattern labelling (issue 11) vs symmetry and profile.
add_executable(patterns_bench patterns_bench.cpp)
target_compile_options(patterns_bench PRIVATE ${SHAKELAB_WARNINGS})
target_link_libraries(patterns_bench PRIVATE shakelab::vision opencv_imgproc)
# Cost of the damaged-HDF5 probe before every HDF5 input (issue 15, hdf5_probe.hpp).
add_executable(hdf5_probe_bench hdf5_probe_bench.cpp)
target_compile_options(hdf5_probe_bench PRIVATE ${SHAKELAB_WARNINGS})
target_compile_definitions(hdf5_probe_bench PRIVATE SHAKELAB_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
target_link_libraries(hdf5_probe_bench PRIVATE shakelab::core shakelab_hdf5 benchmark::benchmark)
# Image bed signal against the particles' (docs/fidelity.md section 16).
add_executable(bed_signal_compare bed_signal_compare.cpp)
target_compile_options(bed_signal_compare PRIVATE ${SHAKELAB_WARNINGS})
target_link_libraries(bed_signal_compare PRIVATE shakelab::sim)
