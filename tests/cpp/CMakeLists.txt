# GoogleTest suite of mlr::core: one file per source concept, named after it.
find_package(GTest REQUIRED)
include(GoogleTest)

file(GLOB MLR_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
if(MLR_BUILD_SIM)
  file(GLOB MLR_SIM_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/sim/*_test.cpp)
  list(APPEND MLR_TEST_SOURCES ${MLR_SIM_TEST_SOURCES})
endif()
add_executable(mlr_tests ${MLR_TEST_SOURCES})
target_link_libraries(mlr_tests PRIVATE mlr::core GTest::gtest GTest::gtest_main ${OpenCV_LIBS})
if(MLR_BUILD_SIM)
  target_link_libraries(mlr_tests PRIVATE mlr::sim)
  target_include_directories(mlr_tests PRIVATE ${PROJECT_SOURCE_DIR}/sim/src)
endif()
# the tests reach the internal headers (kernels, archive) on purpose
target_include_directories(mlr_tests PRIVATE ${PROJECT_SOURCE_DIR}/cpp/src)
target_compile_options(mlr_tests PRIVATE -Wall -Wextra -Wno-psabi)
# GoogleTest and Eigen, parsed once for the whole suite instead of once a file
target_precompile_headers(mlr_tests PRIVATE <gtest/gtest.h> <Eigen/Core> <Eigen/QR> <Eigen/SVD>
  <algorithm> <cmath> <filesystem> <functional> <random> <string> <vector>)
# MLR_UNITY_TESTS (scripts/test.sh and scripts/sanitize.sh set it): six files to a
# translation unit. The files share most of their template instances (Eigen's products
# and decompositions, GoogleTest's), so a whole build takes about half as long; off, one
# file at a time, the quickest rebuild after editing one.
option(MLR_UNITY_TESTS "Compile the C++ tests six files to a translation unit" OFF)
set_target_properties(mlr_tests PROPERTIES UNITY_BUILD ${MLR_UNITY_TESTS} UNITY_BUILD_BATCH_SIZE 6)
gtest_discover_tests(mlr_tests DISCOVERY_TIMEOUT 60)
