# mlr: Memory, Learning and Recognition, a learning-from-demonstration controller.
# One build for C++ users (plain CMake) and Python users (scikit-build-core via pip).
cmake_minimum_required(VERSION 3.20)
project(mlr VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
# GCC 12's SLP vectorizer (-O3) can skip the last elements of a float-to-double copy
# loop (g++ 12.2, Debian 12); tests/cpp/compiler_test.cpp holds the case. Off there.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  add_compile_options(-fno-tree-slp-vectorize)
endif()

option(MLR_BUILD_TESTS "Build the GoogleTest suite" ${PROJECT_IS_TOP_LEVEL})
option(MLR_BUILD_PYTHON "Build the Python extension mlr._core" OFF)
option(MLR_BUILD_BENCH "Build the C++ baselines used by bench/" ${PROJECT_IS_TOP_LEVEL})
option(MLR_BUILD_SIM "Build the forklift simulation (needs Bullet, GL, OSMesa and EGL headers)" ON)
option(MLR_BUILD_FUZZERS "Build the libFuzzer targets of tests/fuzz (clang; with MLR_SANITIZE)" OFF)
set(MLR_SANITIZE "" CACHE STRING "Sanitizers for every target: address,undefined or thread (empty: none)")

# scripts/sanitize.sh and scripts/fuzz.sh: every target instrumented alike by the sanitizers
if(MLR_SANITIZE)
  add_compile_options(-fsanitize=${MLR_SANITIZE} -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=${MLR_SANITIZE})
  if(MLR_SANITIZE MATCHES "undefined")
    add_compile_options(-fno-sanitize-recover=undefined)
  endif()
endif()
if(MLR_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "MLR_BUILD_FUZZERS needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
  endif()
  # coverage for the fuzzers: in the library and the fuzz targets (cpp/, tests/fuzz/), not
  # in the tests, which libFuzzer never runs
  set(MLR_FUZZ_COVERAGE -fsanitize=fuzzer-no-link)
endif()

include(GNUInstallDirs)

# system libraries come from Debian packages (scripts/debian-packages.txt)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(nlohmann_json 3.9 REQUIRED)
find_package(Threads REQUIRED)

add_subdirectory(cpp)
if(MLR_BUILD_SIM)
  add_subdirectory(sim)
endif()

if(MLR_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests/cpp)
endif()

if(MLR_BUILD_BENCH)
  add_subdirectory(bench/cpp)
endif()

if(MLR_BUILD_FUZZERS)
  add_subdirectory(tests/fuzz)
endif()

if(MLR_BUILD_PYTHON OR SKBUILD)
  add_subdirectory(python)
endif()

# CMake package so that find_package(mlr) gives mlr::core
include(CMakePackageConfigHelpers)
configure_package_config_file(cmake/mlrConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/mlrConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/mlr)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/mlrConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
if(NOT SKBUILD)
  install(EXPORT mlrTargets NAMESPACE mlr:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/mlr)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/mlrConfig.cmake
                ${CMAKE_CURRENT_BINARY_DIR}/mlrConfigVersion.cmake
          DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/mlr)
endif()
