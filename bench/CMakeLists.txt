# Benchmarks: separate binaries, never part of the test suite. Results go in
# docs/benchmarks.md with the command that produced them.
find_package(benchmark REQUIRED)

add_executable(vision_pipeline_bench vision_pipeline_bench.cpp)
target_link_libraries(vision_pipeline_bench PRIVATE shakelab::vision opencv_videoio)
