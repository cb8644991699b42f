find_package(benchmark REQUIRED)
file(GLOB SKEIN_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp)
add_executable(skein_bench ${SKEIN_BENCH_SOURCES})
# CHOLMOD directly: BM_SparseFactorize times its numeric factorization against skein's.
target_include_directories(skein_bench PRIVATE ${PROJECT_SOURCE_DIR}/src ${CHOLMOD_INCLUDE_DIR})
target_link_libraries(skein_bench PRIVATE skein::skein skein_options benchmark::benchmark_main nlohmann_json::nlohmann_json
                      fmt::fmt PkgConfig::SKEIN_ZMQ ${CHOLMOD_LIBRARY})
target_compile_definitions(skein_bench PRIVATE SKEIN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
skein_build_speed(skein_bench)
if(SKEIN_BUILD_TESTS)
  # The benchmark binary runs (a smoke test, not a timing: timings are read from the benchmark).
  add_test(NAME bench_smoke COMMAND skein_bench --benchmark_filter=/10$ --benchmark_min_time=0.001)
  set_tests_properties(bench_smoke PROPERTIES LABELS unit)
endif()
