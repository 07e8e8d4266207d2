# Benchmarks: separate binaries, never part of the test suite. Results go in
# docs/benchmarks.md with the command that produced them.
find_package(benchmark REQUIRED)

# --- renderer benchmark (issue 5) --------------------------------------------
add_executable(render_bench render_bench.cpp)
target_compile_options(render_bench PRIVATE ${SHAKELAB_WARNINGS})
target_include_directories(render_bench PRIVATE ${CMAKE_SOURCE_DIR}/tests/sim)  # make_sim_file.hpp
target_link_libraries(render_bench PRIVATE shakelab::sim_render benchmark::benchmark)
# --- end renderer benchmark (issue 5) ----------------------------------------
