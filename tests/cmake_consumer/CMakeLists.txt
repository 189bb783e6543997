# A separate project that uses an installed mlr the way a ROS node would.
cmake_minimum_required(VERSION 3.20)
project(mlr_consumer LANGUAGES CXX)
find_package(mlr 0.1 REQUIRED)
add_executable(mlr_consumer main.cpp)
target_link_libraries(mlr_consumer PRIVATE mlr::core)
