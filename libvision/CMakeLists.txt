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
  src/media.cpp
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
  PUBLIC shakelab::core opencv_core opencv_imgproc Eigen3::Eigen
  PRIVATE PkgConfig::FFTW3F Threads::Threads ${CMAKE_DL_LIBS})

# Image and video codecs in a module loaded on first use (media.hpp, issue 14): the
# executables do not link imgcodecs/videoio and start without their ~190 libraries.
add_library(shakelab_media MODULE media/media_module.cpp)
target_include_directories(shakelab_media PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(shakelab_media PRIVATE cxx_std_20)
target_compile_options(shakelab_media PRIVATE ${SHAKELAB_WARNINGS})
target_link_libraries(shakelab_media PRIVATE opencv_core opencv_imgcodecs opencv_videoio)
# Beside build/release/shakelab, where the loader looks first.
set_target_properties(shakelab_media PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
add_dependencies(shakelab_vision shakelab_media)
target_compile_definitions(shakelab_vision PRIVATE SHAKELAB_MEDIA_MODULE_BUILD_PATH="$<TARGET_FILE:shakelab_media>")

# Grey PNG reading and PNG writing on libpng alone, grey TIFF reading on libtiff
# alone (media.hpp, issue 14): a one-pair `shakelab piv a.png b.png` then loads
# libpng and zlib, not the codec module's ~190 libraries, nor libtiff's codecs
# (JPEG, WebP, ZSTD, LZMA, JBIG, LERC). Optional at run time: without them the
# codec module decodes everything.
find_package(PNG REQUIRED)
find_package(TIFF REQUIRED)
add_library(shakelab_imageio MODULE media/png_module.cpp)
target_link_libraries(shakelab_imageio PRIVATE opencv_core PNG::PNG)
add_library(shakelab_tiffio MODULE media/tiff_module.cpp)
target_link_libraries(shakelab_tiffio PRIVATE opencv_core TIFF::TIFF)
foreach(io IN ITEMS shakelab_imageio shakelab_tiffio)
  target_include_directories(${io} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_compile_features(${io} PRIVATE cxx_std_20)
  target_compile_options(${io} PRIVATE ${SHAKELAB_WARNINGS})
  set_target_properties(${io} PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
  add_dependencies(shakelab_vision ${io})
endforeach()
target_compile_definitions(shakelab_vision PRIVATE
  SHAKELAB_IMAGEIO_MODULE_BUILD_PATH="$<TARGET_FILE:shakelab_imageio>"
  SHAKELAB_TIFFIO_MODULE_BUILD_PATH="$<TARGET_FILE:shakelab_tiffio>")
