# C++ baselines for bench/: the seed's learning engine (cv::PCA) timed on the same data
# as mlr, so that bench/learn_bench.py can compare both from one invocation.
add_executable(mlr_seed_pca_learn seed_pca_learn.cpp)
target_compile_features(mlr_seed_pca_learn PRIVATE cxx_std_20)
target_include_directories(mlr_seed_pca_learn PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(mlr_seed_pca_learn PRIVATE ${OpenCV_LIBS} nlohmann_json::nlohmann_json)
target_compile_options(mlr_seed_pca_learn PRIVATE -Wall -Wextra)
