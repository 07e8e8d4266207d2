# Benchmarks: separate binaries, never part of the test suite. Results go in
# docs/benchmarks.md with the command that produced them.
find_package(benchmark REQUIRED)

# libsim benchmarks
add_executable(sim_bench sim_bench.cpp)
target_compile_options(sim_bench PRIVATE ${SHAKELAB_WARNINGS})
target_link_libraries(sim_bench PRIVATE shakelab::sim benchmark::benchmark)
