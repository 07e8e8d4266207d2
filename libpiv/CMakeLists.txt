# libpiv: adaptive-correlation PIV (issue 3).
add_library(shakelab_piv
  src/analysis.cpp
  src/correlator.cpp
  src/evaluate.cpp
  src/field.cpp
  src/validation.cpp
  src/worker_pool.cpp
  src/field_io.cpp
  src/pair_stream.cpp
  src/pair_pipeline.cpp
  src/synthetic_flow.cpp
)
add_library(shakelab::piv ALIAS shakelab_piv)
target_include_directories(shakelab_piv PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(shakelab_piv PUBLIC cxx_std_20)
target_compile_options(shakelab_piv PRIVATE ${SHAKELAB_WARNINGS})
# FFTW is public: correlator.hpp exposes fftwf_plan in FftPlans.
target_link_libraries(shakelab_piv PUBLIC shakelab::vision PkgConfig::FFTW3F PRIVATE Threads::Threads)
