# libFuzzer targets of the scenario reader (skein_fuzz_scenario) and of skein serve's message
# parser with the epoch conversion (skein_fuzz_protocol). The scenario reader: any byte string must give a Scenario or an
# InputError, with no crash, sanitizer report, other exception or hang. Clang only; built by
# scripts/fuzz.sh (in build-fuzz/, or in scripts/test.sh's sanitizer build). Only the reader and what it links
# are compiled, instrumented for coverage (fuzzer-no-link) and checked by ASan + UBSan.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "SKEIN_BUILD_FUZZ needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
endif()

set(SKEIN_FUZZ_SANITIZERS address,undefined)
file(GLOB SKEIN_READER_SOURCES CONFIGURE_DEPENDS
     ${PROJECT_SOURCE_DIR}/src/io/*.cpp ${PROJECT_SOURCE_DIR}/src/core/*.cpp
     ${PROJECT_SOURCE_DIR}/src/sensing/*.cpp)
add_library(skein_fuzz_reader STATIC ${SKEIN_READER_SOURCES})
target_include_directories(skein_fuzz_reader PUBLIC ${PROJECT_SOURCE_DIR}/include PRIVATE ${PROJECT_SOURCE_DIR}/src)
skein_build_speed(skein_fuzz_reader)
target_compile_options(skein_fuzz_reader PRIVATE -fsanitize=fuzzer-no-link,${SKEIN_FUZZ_SANITIZERS}
                       -fno-sanitize-recover=all -fno-omit-frame-pointer)
# The neighbour searches' sort compares millions of cells for a large swarm: comparison
# tracing there guides no mutation and costs most of the run time.
set_source_files_properties(${PROJECT_SOURCE_DIR}/src/io/proximity.cpp DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}
                            PROPERTIES COMPILE_OPTIONS -fno-sanitize-coverage=trace-cmp)
target_link_libraries(skein_fuzz_reader PUBLIC Eigen3::Eigen skein_arch yaml-cpp fmt::fmt nlohmann_json::nlohmann_json
                      simdjson::simdjson
                      PRIVATE skein_options)

add_executable(skein_fuzz_scenario scenario_fuzz.cpp)
target_compile_options(skein_fuzz_scenario PRIVATE -fsanitize=fuzzer,${SKEIN_FUZZ_SANITIZERS}
                       -fno-sanitize-recover=all -fno-omit-frame-pointer)
target_link_options(skein_fuzz_scenario PRIVATE -fsanitize=fuzzer,${SKEIN_FUZZ_SANITIZERS})
target_link_libraries(skein_fuzz_scenario PRIVATE skein_fuzz_reader skein_options)

# The message parser: any byte string gives a Message or an InputError; an epoch's readings
# round-trip through write_epoch_message and convert without a crash.
add_executable(skein_fuzz_protocol protocol_fuzz.cpp)
target_compile_options(skein_fuzz_protocol PRIVATE -fsanitize=fuzzer,${SKEIN_FUZZ_SANITIZERS}
                       -fno-sanitize-recover=all -fno-omit-frame-pointer)
target_link_options(skein_fuzz_protocol PRIVATE -fsanitize=fuzzer,${SKEIN_FUZZ_SANITIZERS})
target_link_libraries(skein_fuzz_protocol PRIVATE skein_fuzz_reader skein_options)

# The log readers (io/measurement_log.h), seeded by SKEIN_FUZZ_TARGET=log scripts/fuzz.sh from fuzz/log-seeds/.
add_executable(skein_fuzz_log log_fuzz.cpp)
target_compile_options(skein_fuzz_log PRIVATE -fsanitize=fuzzer,${SKEIN_FUZZ_SANITIZERS}
                       -fno-sanitize-recover=all -fno-omit-frame-pointer)
target_link_options(skein_fuzz_log PRIVATE -fsanitize=fuzzer,${SKEIN_FUZZ_SANITIZERS})
target_compile_definitions(skein_fuzz_log PRIVATE SKEIN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(skein_fuzz_log PRIVATE skein_fuzz_reader skein_options)
