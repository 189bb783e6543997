# mlr::sim: the forklift warehouse (Bullet collision, OpenGL through OSMesa or EGL,
# both loaded at run time) and its environment, ForkliftEnv.
find_path(BULLET_INCLUDE_DIR btBulletCollisionCommon.h PATH_SUFFIXES bullet REQUIRED)
find_library(BULLET_COLLISION_LIBRARY BulletCollision REQUIRED)
find_library(BULLET_LINEARMATH_LIBRARY LinearMath REQUIRED)
# GL, OSMesa and EGL headers only: the libraries are opened with dlopen when the
# first frame is drawn, so that a machine without them still builds and steps
find_path(MLR_GL_INCLUDE_DIR GL/gl.h REQUIRED)
find_path(MLR_OSMESA_INCLUDE_DIR GL/osmesa.h REQUIRED)
find_path(MLR_EGL_INCLUDE_DIR EGL/egl.h REQUIRED)

file(GLOB MLR_SIM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(mlr_sim STATIC ${MLR_SIM_SOURCES})
add_library(mlr::sim ALIAS mlr_sim)
target_compile_features(mlr_sim PUBLIC cxx_std_20)
target_include_directories(mlr_sim
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src ${MLR_GL_INCLUDE_DIR} ${MLR_OSMESA_INCLUDE_DIR} ${MLR_EGL_INCLUDE_DIR})
target_include_directories(mlr_sim SYSTEM PRIVATE ${BULLET_INCLUDE_DIR})
target_link_libraries(mlr_sim
  PUBLIC mlr::core
  PRIVATE ${BULLET_COLLISION_LIBRARY} ${BULLET_LINEARMATH_LIBRARY} ${CMAKE_DL_LIBS} Threads::Threads)
target_compile_options(mlr_sim PRIVATE -Wall -Wextra -Wno-psabi)
