# Sourced by scripts/install.sh and scripts/test.sh: where ccache is installed, CMake
# compiles through it (CMAKE_<LANG>_COMPILER_LAUNCHER, read by CMake >= 3.17 when a build
# folder is configured), so that a build of the same sources with the same flags in
# another folder of this checkout takes the objects from the cache: the tests' Release
# build reuses the library pip compiled. (No CCACHE_BASEDIR: it rewrites paths relative
# to each compile's folder, which differ between Ninja's builds and Make's.)
if command -v ccache >/dev/null 2>&1; then
  export CMAKE_C_COMPILER_LAUNCHER="${CMAKE_C_COMPILER_LAUNCHER:-ccache}"
  export CMAKE_CXX_COMPILER_LAUNCHER="${CMAKE_CXX_COMPILER_LAUNCHER:-ccache}"
fi
