cmake_minimum_required(VERSION 3.25)
project(shakelab VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Video analysis and event-driven simulation of vibrated granular matter")

# Build types, warnings and sanitizers are chosen in CMakePresets.json.
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(SHAKELAB_BUILD_TESTS "Build the GoogleTest suite" ON)
option(SHAKELAB_BUILD_BENCH "Build the benchmarks" ON)
option(SHAKELAB_BUILD_FUZZ "Build the libFuzzer targets (clang; the fuzz preset)" OFF)
set(SHAKELAB_WARNINGS "" CACHE STRING "Extra compile options applied to shakelab targets (set by presets)")

# Link only the shared libraries a binary actually uses (Debian does not default to
# it): start-up time is dominated by loading libraries (issue 14, docs/benchmarks.md).
add_link_options("LINKER:--as-needed")

find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(HDF5 REQUIRED COMPONENTS CXX)
find_package(ZLIB REQUIRED)  # core checks deflated HDF5 chunks itself (hdf5_chunks.hpp)
find_package(PkgConfig REQUIRED)
pkg_check_modules(FFTW3F REQUIRED IMPORTED_TARGET fftw3f)
find_package(CLI11 REQUIRED CONFIG)
find_package(tomlplusplus REQUIRED CONFIG)
find_package(Threads REQUIRED)

# HDF5's FindHDF5 gives variables, not a target: wrap them once here.
add_library(shakelab_hdf5 INTERFACE)
target_include_directories(shakelab_hdf5 SYSTEM INTERFACE ${HDF5_INCLUDE_DIRS})
target_link_libraries(shakelab_hdf5 INTERFACE ${HDF5_CXX_LIBRARIES} ${HDF5_LIBRARIES})
target_compile_definitions(shakelab_hdf5 INTERFACE ${HDF5_DEFINITIONS})

# Source and data locations the tests and tools are built against.
set(SHAKELAB_SHARED_DATA_DIR "${CMAKE_SOURCE_DIR}/../shared/data" CACHE PATH
    "Reference data from other projects (optional; tests skip without it)")

add_subdirectory(libvision)
add_subdirectory(libpiv)
add_subdirectory(libsim)
add_subdirectory(tools)

if(SHAKELAB_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(SHAKELAB_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(SHAKELAB_BUILD_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
