# mlr::core, the C++ library: learning (eigenspace), its file formats and kernels.
add_library(mlr_core
  src/archive.cpp
  src/centred_data.cpp
  src/cpu.cpp
  src/crc32c.cpp
  src/eigenspace.cpp
  src/episodes.cpp
  src/gram.cpp
  src/kernels/chunk_avx2.cpp
  src/kernels/chunk_avx512.cpp
  src/kernels/chunk_scalar.cpp
  src/kernels/gram_amx.cpp
  src/kernels/gram_avx2.cpp
  src/kernels/gram_avx512.cpp
  src/kernels/gram_scalar.cpp
  src/kernels/project_avx2.cpp
  src/kernels/project_avx512.cpp
  src/kernels/project_scalar.cpp
  src/kernels/scan_avx2.cpp
  src/kernels/scan_avx512.cpp
  src/kernels/scan_scalar.cpp
  src/kernels/batch_scan_avx2.cpp
  src/kernels/batch_scan_scalar.cpp
  src/kernels/block_products.cpp
  src/kernels/thin_avx2.cpp
  src/kernels/thin_avx512.cpp
  src/kernels/thin_scalar.cpp
  src/kernels/thin_i16_avx2.cpp
  src/kernels/thin_i16_scalar.cpp
  src/image_header.cpp
  src/images.cpp
  src/input_file.cpp
  src/krylov.cpp
  src/learn.cpp
  src/live_model.cpp
  src/memory.cpp
  src/model.cpp
  src/model_file.cpp
  src/opencv_pca.cpp
  src/opencv_xml.cpp
  src/parallel.cpp
  src/preprocess.cpp
  src/projector.cpp
  src/quantized_products.cpp
  src/recognizer.cpp
  src/recognizer_file.cpp
  src/recording.cpp
  src/sample.cpp
  src/sample_source.cpp
  src/scan_store.cpp
  src/schema.cpp
  src/seed_layout.cpp
  src/symmetric_eigen.cpp
  src/watch.cpp
)
add_library(mlr::core ALIAS mlr_core)
set_target_properties(mlr_core PROPERTIES OUTPUT_NAME mlr EXPORT_NAME core
  VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})
target_compile_features(mlr_core PUBLIC cxx_std_20)
target_include_directories(mlr_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(mlr_core
  PUBLIC Eigen3::Eigen
  PRIVATE ${OpenCV_LIBS} nlohmann_json::nlohmann_json Threads::Threads)
target_compile_definitions(mlr_core PUBLIC MLR_VERSION="${PROJECT_VERSION}")
target_compile_options(mlr_core PRIVATE -Wall -Wextra -Wno-psabi -fopenmp-simd ${MLR_FUZZ_COVERAGE})

install(TARGETS mlr_core EXPORT mlrTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/mlr DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

# the standalone recognizer: plain CMake installs it in bin/, pip in the environment's scripts
add_executable(mlr_recognize tools/mlr_recognize.cpp)
set_target_properties(mlr_recognize PROPERTIES OUTPUT_NAME mlr-recognize)
target_link_libraries(mlr_recognize PRIVATE mlr::core nlohmann_json::nlohmann_json)
target_compile_options(mlr_recognize PRIVATE -Wall -Wextra)
# --sim, the closed loop in the forklift simulation (mlr::sim is defined after cpp/)
if(MLR_BUILD_SIM)
  target_sources(mlr_recognize PRIVATE tools/sim_loop.cpp)
  target_link_libraries(mlr_recognize PRIVATE mlr::sim)
  target_compile_definitions(mlr_recognize PRIVATE MLR_WITH_SIM=1)
endif()
if(SKBUILD)
  install(TARGETS mlr_recognize RUNTIME DESTINATION ${SKBUILD_SCRIPTS_DIR})
else()
  install(TARGETS mlr_recognize RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
