# C++ baselines for bench/: the seed's learning (cv::PCA) and recognition (cv::PCA::project
# plus a cv::Mat loop) engines timed on the same data as mlr, and this machine's memory read
# bandwidth, so that bench/learn_bench.py and bench/recognize_bench.py compare from one
# invocation. npy_reader.h and loaded_libraries.h are shared by the baselines.
add_executable(mlr_seed_pca_learn seed_pca_learn.cpp)
add_executable(mlr_seed_recognize seed_recognize.cpp)
foreach(target mlr_seed_pca_learn mlr_seed_recognize)
  target_compile_features(${target} PRIVATE cxx_std_20)
  target_include_directories(${target} PRIVATE ${OpenCV_INCLUDE_DIRS})
  target_link_libraries(${target} PRIVATE ${OpenCV_LIBS} nlohmann_json::nlohmann_json)
  target_compile_options(${target} PRIVATE -Wall -Wextra)
endforeach()

# the bandwidth probe must use this CPU's widest loads: -O3 -march=native on it alone
include(CheckCXXCompilerFlag)
check_cxx_compiler_flag(-march=native MLR_BENCH_HAS_MARCH_NATIVE)
add_executable(mlr_read_bandwidth read_bandwidth.cpp)
target_compile_features(mlr_read_bandwidth PRIVATE cxx_std_20)
target_link_libraries(mlr_read_bandwidth PRIVATE nlohmann_json::nlohmann_json Threads::Threads)
target_compile_options(mlr_read_bandwidth PRIVATE -Wall -Wextra -O3
  $<$<BOOL:${MLR_BENCH_HAS_MARCH_NATIVE}>:-march=native>)

# the integer-multiply peak the exact Gram and the thin int16 products are measured against
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  add_executable(mlr_madd_peak madd_peak.cpp)
  target_compile_features(mlr_madd_peak PRIVATE cxx_std_20)
  target_link_libraries(mlr_madd_peak PRIVATE nlohmann_json::nlohmann_json Threads::Threads)
  target_compile_options(mlr_madd_peak PRIVATE -Wall -Wextra -O2)
endif()
