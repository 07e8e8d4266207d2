add_library(shakelab_vision
  src/auto_mask.cpp
  src/base.cpp
  src/binarize.cpp
  src/frame_sink.cpp
  src/frame_source.cpp
  src/hdf5_io.cpp
  src/interrupt.cpp
  src/output_file.cpp
  src/parse.cpp
  src/plot.cpp
  src/profile.cpp
  src/progress.cpp
  src/symmetry.cpp
  src/synthetic.cpp
)
add_library(shakelab::vision ALIAS shakelab_vision)
target_include_directories(shakelab_vision PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(shakelab_vision PUBLIC cxx_std_20)
target_compile_options(shakelab_vision PRIVATE ${SHAKELAB_WARNINGS})
target_compile_definitions(shakelab_vision PRIVATE SHAKELAB_VERSION="${PROJECT_VERSION}")
target_link_libraries(shakelab_vision
  PUBLIC opencv_core opencv_imgproc shakelab_hdf5 Eigen3::Eigen
  PRIVATE opencv_imgcodecs opencv_videoio PkgConfig::FFTW3F Threads::Threads)
