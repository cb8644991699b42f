# A project outside skein's tree, built against an installed skein: it sees only the install
# prefix (CMAKE_PREFIX_PATH), never skein's sources or build tree.
cmake_minimum_required(VERSION 3.25)
project(skein_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(skein 0.1 CONFIG REQUIRED)
message(STATUS "skein ${skein_VERSION} from ${skein_DIR}: SKEIN_AVX2=${SKEIN_AVX2} SKEIN_SHARED=${SKEIN_SHARED} "
               "SKEIN_DATA_DIR=${SKEIN_DATA_DIR}")

add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE skein::skein)
target_compile_definitions(consumer PRIVATE SKEIN_SCENARIO="${SKEIN_DATA_DIR}/scenarios/paper-localization.yaml")
