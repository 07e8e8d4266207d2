# libFuzzer targets (issue 15), built only in the "fuzz" preset (clang++,
# -fsanitize=fuzzer-no-link,address,undefined for every library, fuzzer main here).
# Short run: tests/fuzz/run_short.sh (the ctest test fuzz_short); longer runs:
# docs/formats.md, "Fuzzing".
foreach(target fuzz_scene fuzz_checkpoint fuzz_frames)
  add_executable(${target} ${target}.cpp)
  target_link_libraries(${target} PRIVATE shakelab::sim shakelab::vision)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer,address,undefined)
endforeach()
