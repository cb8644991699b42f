find_package(benchmark REQUIRED)
file(GLOB SKEIN_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp)
add_executable(skein_bench ${SKEIN_BENCH_SOURCES})
target_link_libraries(skein_bench PRIVATE skein::skein skein_options benchmark::benchmark_main)
