# Benchmarks: separate binaries, never part of the test suite. Results go in
# docs/benchmarks.md with the command that produced them.
find_package(benchmark REQUIRED)
