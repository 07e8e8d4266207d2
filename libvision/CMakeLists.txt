# The core under the three libraries (error type, HDF5 helpers, .partial outputs,
# the FFTW plan wrapper with its planner lock): libvision/core/.
add_subdirectory(core)

add_library(shakelab_vision
  src/auto_mask.cpp
  src/base.cpp
  src/base_io.cpp
  src/base_motion.cpp
  src/binarize.cpp
  src/drive_frequency.cpp
  src/frame_sink.cpp
  src/frame_source.cpp
  src/parse.cpp
  src/pattern_bed.cpp
  src/patterns.cpp
  src/patterns_io.cpp
  src/profile.cpp
  src/profile_io.cpp
  src/symmetry.cpp
  src/symmetry_bed_io.cpp
  src/symmetry_io.cpp
  src/synthetic.cpp
)
add_library(shakelab::vision ALIAS shakelab_vision)
target_include_directories(shakelab_vision PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(shakelab_vision PUBLIC cxx_std_20)
target_compile_options(shakelab_vision PRIVATE ${SHAKELAB_WARNINGS})
target_link_libraries(shakelab_vision
  PUBLIC shakelab::core opencv_core opencv_imgproc shakelab_hdf5 Eigen3::Eigen
  PRIVATE opencv_imgcodecs opencv_videoio PkgConfig::FFTW3F Threads::Threads)
