# libFuzzer targets, one per parser of what mlr reads (docs/reliability.md), and the
# program that writes their seed corpora. Built by scripts/fuzz.sh with clang.
file(GLOB MLR_FUZZ_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_fuzz.cpp)
foreach(source ${MLR_FUZZ_SOURCES})
  get_filename_component(name ${source} NAME_WE)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE mlr::core)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/cpp/src)
  target_compile_options(${name} PRIVATE ${MLR_FUZZ_COVERAGE})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
endforeach()
add_executable(make_corpus make_corpus.cpp)
target_link_libraries(make_corpus PRIVATE mlr::core)
