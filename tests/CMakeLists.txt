find_package(GTest REQUIRED)
include(GoogleTest)
file(GLOB_RECURSE SKEIN_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
add_executable(skein_tests ${SKEIN_TEST_SOURCES})
target_include_directories(skein_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(skein_tests PRIVATE skein::skein skein_options GTest::gtest_main nlohmann_json::nlohmann_json fmt::fmt
                      PkgConfig::SKEIN_ZMQ)
target_compile_definitions(skein_tests PRIVATE SKEIN_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data"
                           SKEIN_SOURCE_DIR="${PROJECT_SOURCE_DIR}" SKEIN_CLI="$<TARGET_FILE:skein_cli>")
add_dependencies(skein_tests skein_cli)
skein_build_speed(skein_tests)
# Two labels: `statistical`, the Monte Carlo tests (an estimator or a bound against thousands of
# draws, closed-loop runs over many trials, the whole reproduction), and `unit`, every other
# test. The label comes from a naming convention, not a list: a Monte Carlo test's suite name
# ends in `MonteCarlo` (`TEST(EkfMonteCarlo, …)`, `TEST_P(ScoreMonteCarlo, …)`,
# `TYPED_TEST(RangeLawMonteCarlo, …)`, whose names read `RangeLawMonteCarlo/0.…`). `ctest -L unit`
# is the quick loop while working; scripts/test.sh runs both.
set(SKEIN_STATISTICAL_FILTER "*MonteCarlo.*:*MonteCarlo/*")
gtest_discover_tests(skein_tests DISCOVERY_TIMEOUT 60 TEST_FILTER "${SKEIN_STATISTICAL_FILTER}"
                     PROPERTIES LABELS statistical)
gtest_discover_tests(skein_tests DISCOVERY_TIMEOUT 60 TEST_FILTER "-${SKEIN_STATISTICAL_FILTER}"
                     PROPERTIES LABELS unit)

# The allocation count of the closed loop replaces malloc and operator new: its own binary.
add_executable(skein_allocation_tests sim/allocation_check.cpp)
target_include_directories(skein_allocation_tests PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(skein_allocation_tests PRIVATE skein::skein skein_options GTest::gtest_main)
target_compile_definitions(skein_allocation_tests PRIVATE SKEIN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(skein_allocation_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit)

add_subdirectory(install)

# The scripts' interpreter: Debian's python3, as the CLI's plots use.
if(EXISTS /usr/bin/python3)
  set(SKEIN_TEST_PYTHON /usr/bin/python3)
else()
  set(SKEIN_TEST_PYTHON python3)
endif()
# docs/architecture.md lists every folder dependency that the #include lines have, and no other.
add_test(NAME architecture COMMAND ${SKEIN_TEST_PYTHON} ${PROJECT_SOURCE_DIR}/scripts/include_graph.py
         --check ${PROJECT_SOURCE_DIR}/docs/architecture.md)
set_tests_properties(architecture PROPERTIES LABELS unit)
# The Python reference client (examples/swarm_client.py) flies a short session against
# `skein serve` when python3 has zmq and numpy.
execute_process(COMMAND ${SKEIN_TEST_PYTHON} -c "import zmq, numpy" RESULT_VARIABLE SKEIN_PYTHON_ZMQ_MISSING
                OUTPUT_QUIET ERROR_QUIET)
if(SKEIN_PYTHON_ZMQ_MISSING EQUAL 0)
  set(SKEIN_CLIENT_ENDPOINT ipc://${CMAKE_CURRENT_BINARY_DIR}/swarm-client-test.sock)
  add_test(NAME swarm_client
           COMMAND sh -c "\"$1\" serve --scenario \"$2/scenarios/paper-formation-los.yaml\" --bind $3 >/dev/null & s=$!; \
\"$4\" \"$2/examples/swarm_client.py\" --connect $3 --epochs 150 --require-progress; r=$?; \
[ $r -eq 0 ] || kill $s; wait $s; exit $r"
                   sh $<TARGET_FILE:skein_cli> ${PROJECT_SOURCE_DIR} ${SKEIN_CLIENT_ENDPOINT} ${SKEIN_TEST_PYTHON})
  set_tests_properties(swarm_client PROPERTIES LABELS unit TIMEOUT 60)
else()
  message(STATUS "python3-zmq or python3-numpy missing: the swarm_client test is left out")
endif()
