# Benchmarks: separate binaries, never part of the test suite. Results go in
# docs/benchmarks.md with the command that produced them.
find_package(benchmark REQUIRED)

# Temporal symmetry (libvision/src/symmetry.cpp) vs the profile pipeline.
add_executable(symmetry_bench symmetry_bench.cpp)
target_compile_options(symmetry_bench PRIVATE ${SHAKELAB_WARNINGS})
target_link_libraries(symmetry_bench PRIVATE shakelab::vision)
