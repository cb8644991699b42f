find_package(GTest REQUIRED)
include(GoogleTest)
file(GLOB SKEIN_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
add_executable(skein_tests ${SKEIN_TEST_SOURCES})
target_link_libraries(skein_tests PRIVATE skein::skein skein_options GTest::gtest_main nlohmann_json::nlohmann_json)
target_compile_definitions(skein_tests PRIVATE SKEIN_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data"
                           SKEIN_SOURCE_DIR="${PROJECT_SOURCE_DIR}" SKEIN_CLI="$<TARGET_FILE:skein_cli>")
add_dependencies(skein_tests skein_cli)
gtest_discover_tests(skein_tests DISCOVERY_TIMEOUT 60)

