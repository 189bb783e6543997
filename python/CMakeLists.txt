# mlr._core, the private extension behind the mlr Python package.
find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 2.12 CONFIG REQUIRED)

pybind11_add_module(_core MODULE
  src/module.cpp
  src/arrays.cpp
  src/bind_eigenspace.cpp
  src/bind_episodes.cpp
  src/bind_errors.cpp
  src/bind_images.cpp
  src/bind_learn.cpp
  src/bind_memory.cpp
  src/bind_model.cpp
  src/bind_preprocess.cpp
  src/bind_recognizer.cpp
  src/bind_seed_layout.cpp
  src/bind_system.cpp
)
target_link_libraries(_core PRIVATE mlr::core)
if(MLR_BUILD_SIM)
  target_sources(_core PRIVATE src/bind_forklift_env.cpp)
  target_link_libraries(_core PRIVATE mlr::sim)
  target_compile_definitions(_core PRIVATE MLR_WITH_SIM=1)
endif()
target_compile_options(_core PRIVATE -Wall -Wextra)
install(TARGETS _core LIBRARY DESTINATION mlr)
