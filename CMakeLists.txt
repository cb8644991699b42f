cmake_minimum_required(VERSION 3.25)
project(skein VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Joint anchor-free localization and formation navigation of UAV swarms")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SKEIN_BUILD_TESTS "Build the GoogleTest suite" ON)
option(SKEIN_BUILD_BENCH "Build the Google Benchmark suite" ON)
option(SKEIN_WERROR "Treat warnings as errors" ON)
option(SKEIN_AVX2 "Target x86-64-v3 (AVX2 + FMA); OFF builds for the x86-64 baseline" OFF)
option(BUILD_SHARED_LIBS "Build libskein as a shared library (OFF: static)" ON)
option(SKEIN_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(SKEIN_BUILD_PYTHON "Build the Python bindings (pybind11, Debian's python3; docs/python.md)" ON)
option(SKEIN_BUILD_FUZZ "Build the libFuzzer target of the scenario reader (clang; scripts/fuzz.sh)" OFF)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(fmt REQUIRED)
# simdjson (Debian libsimdjson-dev): the reader of skein serve's messages (io/protocol.cpp).
find_package(simdjson REQUIRED)
# CHOLMOD (Debian libsuitesparse-dev): the supernodal factor of the sparse bound, the paper
# model's draw and the sparse filter and smoother, with its METIS nested-dissection ordering
# (CHOLMOD links METIS itself).
find_path(CHOLMOD_INCLUDE_DIR suitesparse/cholmod.h)
find_library(CHOLMOD_LIBRARY cholmod)
if(NOT CHOLMOD_INCLUDE_DIR OR NOT CHOLMOD_LIBRARY)
  message(FATAL_ERROR "CHOLMOD not found: install Debian's libsuitesparse-dev (scripts/setup.sh does)")
endif()

# ZeroMQ (Debian libzmq3-dev + cppzmq-dev, header-only C++ binding): the transport of skein serve.
find_package(PkgConfig REQUIRED)
pkg_check_modules(SKEIN_ZMQ REQUIRED IMPORTED_TARGET cppzmq)

# Project-wide compile settings live on an interface target, not in global flags.
add_library(skein_options INTERFACE)
target_compile_options(skein_options INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
                       -Wno-sign-conversion $<$<BOOL:${SKEIN_WERROR}>:-Werror>
                       # GCC 12 reports Eigen's AVX loads of fixed 2-vectors as out of bounds
                       # (a known false positive); the ASan build checks real bounds.
                       $<$<CXX_COMPILER_ID:GNU>:-Wno-array-bounds>)
# SKEIN_AVX2 targets x86-64-v3 rather than -march=native: as fast here for the dense Cholesky,
# runs on any AVX2 machine, and avoids GCC 12's false -Wmaybe-uninitialized in the AVX-512
# headers. Eigen's vectorization and alignment depend on the flag and Eigen types cross skein's
# API, so the flag is part of skein's usage requirements (skein_arch, linked PUBLIC and exported
# as skein::arch). FMA rounds differently and the closed loop is chaotic: the two builds print
# different last digits of the closed-loop figures (scripts/reproduce.sh builds with AVX2 where
# the CPU has it).
add_library(skein_arch INTERFACE)
set_target_properties(skein_arch PROPERTIES EXPORT_NAME arch)
if(SKEIN_AVX2)
  include(CheckCXXCompilerFlag)
  check_cxx_compiler_flag(-march=x86-64-v3 SKEIN_HAS_X86_64_V3)
  if(NOT SKEIN_HAS_X86_64_V3)
    message(FATAL_ERROR "SKEIN_AVX2=ON but ${CMAKE_CXX_COMPILER} does not accept -march=x86-64-v3")
  endif()
  target_compile_options(skein_arch INTERFACE -march=x86-64-v3)
endif()
if(SKEIN_SANITIZE)
  target_compile_options(skein_options INTERFACE -fsanitize=address,undefined -fno-sanitize-recover=all
                         -fno-omit-frame-pointer)
  target_link_options(skein_options INTERFACE -fsanitize=address,undefined)
endif()

# Build speed: with SKEIN_UNITY, each of skein's own targets compiles its sources in batches of
# SKEIN_UNITY_BATCH as one translation unit each, so that the headers and the inline code they
# share are parsed and optimized once per batch rather than once per source. A source with its
# own compile options is compiled alone (CMake's rule). A batch shares one anonymous namespace:
# the file-local names of a target's sources are distinct (a clash is a compile error).
option(SKEIN_UNITY "Compile each target's sources in unity batches" ON)
set(SKEIN_UNITY_BATCH 12 CACHE STRING "Sources per unity batch (SKEIN_UNITY)")
function(skein_build_speed target)
  if(SKEIN_UNITY)
    set_target_properties(${target} PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE ${SKEIN_UNITY_BATCH})
  endif()
endfunction()

file(GLOB_RECURSE SKEIN_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/*.cpp)
add_library(skein ${SKEIN_SOURCES})
add_library(skein::skein ALIAS skein)
# yaml-cpp 0.7's inline node code trips GCC 12's -Wdangling-pointer (a known false positive).
set_source_files_properties(${PROJECT_SOURCE_DIR}/src/io/scenario.cpp ${PROJECT_SOURCE_DIR}/src/io/sweep.cpp
                            ${PROJECT_SOURCE_DIR}/src/io/yaml_document.cpp PROPERTIES COMPILE_OPTIONS $<$<CXX_COMPILER_ID:GNU>:-Wno-dangling-pointer>)
target_include_directories(skein PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>)
target_link_libraries(skein PUBLIC Eigen3::Eigen skein_arch PRIVATE $<BUILD_INTERFACE:skein_options> yaml-cpp fmt::fmt
                      nlohmann_json::nlohmann_json simdjson::simdjson ${CHOLMOD_LIBRARY})
# src/ holds the internal headers (not installed): reachable by the library, its tests and benchmarks.
target_include_directories(skein PRIVATE ${PROJECT_SOURCE_DIR}/src ${CHOLMOD_INCLUDE_DIR})
skein_build_speed(skein)

file(GLOB SKEIN_CLI_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/apps/skein/*.cpp)
add_executable(skein_cli ${SKEIN_CLI_SOURCES})
set_target_properties(skein_cli PROPERTIES OUTPUT_NAME skein)
skein_build_speed(skein_cli)
target_link_libraries(skein_cli PRIVATE skein::skein skein_options CLI11::CLI11 fmt::fmt nlohmann_json::nlohmann_json
                      PkgConfig::SKEIN_ZMQ)
target_compile_definitions(skein_cli PRIVATE SKEIN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

if(SKEIN_BUILD_TESTS)
  enable_testing()
endif()
# Before tests/: the install test imports the installed package with this interpreter.
if(SKEIN_BUILD_PYTHON)
  add_subdirectory(python)
endif()
if(SKEIN_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(SKEIN_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(SKEIN_BUILD_FUZZ)
  add_subdirectory(fuzz)
endif()

# ---- Install and export: cmake --install, then find_package(skein CONFIG) ------------------
# Layout (GNUInstallDirs): include/skein/** (the public headers), lib/libskein, bin/skein,
# share/skein/{scenarios/*.yaml,skein_plot.py}, lib/cmake/skein/skein{Config,ConfigVersion,Targets}.cmake.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
set(SKEIN_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/skein)
set(SKEIN_INSTALL_DATADIR ${CMAKE_INSTALL_DATADIR}/skein)
target_include_directories(skein PUBLIC $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
set_target_properties(skein PROPERTIES VERSION ${PROJECT_VERSION}
                      SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})
# The installed CLI finds its data and its library relative to its own executable, so the
# installed tree can be moved as a whole.
file(RELATIVE_PATH SKEIN_BIN_TO_DATA ${CMAKE_INSTALL_FULL_BINDIR} ${CMAKE_INSTALL_FULL_DATADIR}/skein)
file(RELATIVE_PATH SKEIN_BIN_TO_LIB ${CMAKE_INSTALL_FULL_BINDIR} ${CMAKE_INSTALL_FULL_LIBDIR})
target_compile_definitions(skein_cli PRIVATE SKEIN_BIN_TO_DATA="${SKEIN_BIN_TO_DATA}")
# The Python package (the sweep's cluster runner): installed beside the CLI, else the build tree's.
if(NOT DEFINED SKEIN_PYTHON_INSTALL_DIR)
  set(SKEIN_PYTHON_FULL_INSTALL_DIR ${CMAKE_INSTALL_FULL_LIBDIR}/python3/dist-packages)
elseif(IS_ABSOLUTE ${SKEIN_PYTHON_INSTALL_DIR})
  set(SKEIN_PYTHON_FULL_INSTALL_DIR ${SKEIN_PYTHON_INSTALL_DIR})
else()
  set(SKEIN_PYTHON_FULL_INSTALL_DIR ${CMAKE_INSTALL_PREFIX}/${SKEIN_PYTHON_INSTALL_DIR})
endif()
file(RELATIVE_PATH SKEIN_BIN_TO_PYTHON ${CMAKE_INSTALL_FULL_BINDIR} ${SKEIN_PYTHON_FULL_INSTALL_DIR})
target_compile_definitions(skein_cli PRIVATE SKEIN_BIN_TO_PYTHON="${SKEIN_BIN_TO_PYTHON}"
                           SKEIN_PYTHON_BUILD_DIR="${PROJECT_BINARY_DIR}/python")
set_target_properties(skein_cli PROPERTIES INSTALL_RPATH "$ORIGIN/${SKEIN_BIN_TO_LIB}")

install(TARGETS skein skein_arch EXPORT skeinTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/skein DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.h")
install(TARGETS skein_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY scenarios/ DESTINATION ${SKEIN_INSTALL_DATADIR}/scenarios FILES_MATCHING PATTERN "*.yaml")
install(PROGRAMS scripts/skein_plot.py DESTINATION ${SKEIN_INSTALL_DATADIR})
install(EXPORT skeinTargets NAMESPACE skein:: DESTINATION ${SKEIN_INSTALL_CMAKEDIR})
configure_package_config_file(cmake/skeinConfig.cmake.in ${PROJECT_BINARY_DIR}/skeinConfig.cmake
                              INSTALL_DESTINATION ${SKEIN_INSTALL_CMAKEDIR} PATH_VARS SKEIN_INSTALL_DATADIR)
# 0.x: a minor release may change the API, so only the same 0.MINOR is compatible.
write_basic_package_version_file(${PROJECT_BINARY_DIR}/skeinConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/skeinConfig.cmake ${PROJECT_BINARY_DIR}/skeinConfigVersion.cmake
        DESTINATION ${SKEIN_INSTALL_CMAKEDIR})
