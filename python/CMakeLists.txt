# skein's Python package (docs/python.md): the extension module skein._skein (pybind11) beside the
# package's pure-Python files and type stubs, laid out in ${SKEIN_PYTHON_BUILD_DIR}/skein so that
# `PYTHONPATH=build/python python3 -c "import skein"` works from the build tree; `cmake --install`
# puts the same package into SKEIN_PYTHON_INSTALL_DIR.

if(SKEIN_SANITIZE)
  # An uninstrumented python3 cannot load an AddressSanitizer-instrumented extension.
  message(WARNING "SKEIN_SANITIZE=ON: the Python bindings are left out (configure with -DSKEIN_BUILD_PYTHON=OFF)")
  return()
endif()

# The interpreter: Debian's /usr/bin/python3 unless the caller names one. Its dist-packages hold
# the numpy, pybind11 and pytest that scripts/setup.sh installs, whereas a python3 found earlier
# on PATH (a pyenv or a virtualenv) may have none of them and would be picked by FindPython.
if(NOT Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "The Python interpreter the bindings are built for")
endif()
find_package(Python3 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 2.10 CONFIG REQUIRED)
include(GNUInstallDirs)

set(SKEIN_PYTHON_BUILD_DIR ${PROJECT_BINARY_DIR}/python)
# Bindings by concept (core, bounds, estimation, sim, …), each file a bind_X(py::module_&) that
# module.cpp calls (bindings.h).
file(GLOB SKEIN_PYTHON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
# NO_EXTRAS: no link-time optimisation and no stripping (the library itself is built without).
pybind11_add_module(skein_python MODULE NO_EXTRAS ${SKEIN_PYTHON_SOURCES})
set_target_properties(skein_python PROPERTIES OUTPUT_NAME _skein
                      LIBRARY_OUTPUT_DIRECTORY ${SKEIN_PYTHON_BUILD_DIR}/skein)
target_link_libraries(skein_python PRIVATE skein::skein skein_options)
skein_build_speed(skein_python)
# A static libskein (BUILD_SHARED_LIBS=OFF) goes into the shared extension: position-independent.
set_target_properties(skein PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_compile_definitions(skein_python PRIVATE SKEIN_VERSION="${PROJECT_VERSION}")

# The package's Python files next to the extension (copied whenever they change).
file(GLOB SKEIN_PYTHON_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/skein/*.py
     ${CMAKE_CURRENT_SOURCE_DIR}/skein/*.pyi ${CMAKE_CURRENT_SOURCE_DIR}/skein/py.typed)
set(SKEIN_PYTHON_COPIES "")
foreach(f ${SKEIN_PYTHON_FILES})
  get_filename_component(name ${f} NAME)
  add_custom_command(OUTPUT ${SKEIN_PYTHON_BUILD_DIR}/skein/${name}
                     COMMAND ${CMAKE_COMMAND} -E copy_if_different ${f} ${SKEIN_PYTHON_BUILD_DIR}/skein/${name}
                     DEPENDS ${f} COMMENT "skein python: ${name}")
  list(APPEND SKEIN_PYTHON_COPIES ${SKEIN_PYTHON_BUILD_DIR}/skein/${name})
endforeach()
add_custom_target(skein_python_files ALL DEPENDS ${SKEIN_PYTHON_COPIES})
add_dependencies(skein_python skein_python_files)

# ---- Install: the interpreter's site directory under the install prefix ----------------------
# Debian's python3 installs into /usr/local/lib/python3.X/dist-packages (its `posix_local`
# scheme, on its sys.path); other interpreters follow their own scheme for the prefix.
execute_process(
  COMMAND ${Python3_EXECUTABLE} -c "import sys, sysconfig
p = sys.argv[1]
if sysconfig.get_default_scheme() == 'posix_local':
    print(f'{p}/lib/python{sys.version_info[0]}.{sys.version_info[1]}/dist-packages', end='')
else:
    print(sysconfig.get_path('platlib', vars={'base': p, 'platbase': p}), end='')" ${CMAKE_INSTALL_PREFIX}
  OUTPUT_VARIABLE SKEIN_PYTHON_SITE RESULT_VARIABLE SKEIN_PYTHON_SITE_FAILED)
if(SKEIN_PYTHON_SITE_FAILED)
  message(FATAL_ERROR "${Python3_EXECUTABLE} could not name its site directory")
endif()
file(RELATIVE_PATH SKEIN_PYTHON_SITE_RELATIVE ${CMAKE_INSTALL_PREFIX} ${SKEIN_PYTHON_SITE})
set(SKEIN_PYTHON_INSTALL_DIR ${SKEIN_PYTHON_SITE_RELATIVE} CACHE STRING
    "Where `cmake --install` puts the Python package skein: relative to the install prefix, or absolute")
# The installed extension finds the installed libskein relative to itself.
if(IS_ABSOLUTE ${SKEIN_PYTHON_INSTALL_DIR})
  set(SKEIN_PYTHON_FULL_INSTALL_DIR ${SKEIN_PYTHON_INSTALL_DIR})
else()
  set(SKEIN_PYTHON_FULL_INSTALL_DIR ${CMAKE_INSTALL_PREFIX}/${SKEIN_PYTHON_INSTALL_DIR})
endif()
file(RELATIVE_PATH SKEIN_PYTHON_TO_LIB ${SKEIN_PYTHON_FULL_INSTALL_DIR}/skein ${CMAKE_INSTALL_FULL_LIBDIR})
# The absolute library directory after it: a copy of the package into another interpreter's site
# directory (scripts/reproduce.sh) still finds libskein.
set_target_properties(skein_python PROPERTIES INSTALL_RPATH "$ORIGIN/${SKEIN_PYTHON_TO_LIB};${CMAKE_INSTALL_FULL_LIBDIR}")
install(TARGETS skein_python LIBRARY DESTINATION ${SKEIN_PYTHON_INSTALL_DIR}/skein)
install(FILES ${SKEIN_PYTHON_FILES} DESTINATION ${SKEIN_PYTHON_INSTALL_DIR}/skein)

# ---- Tests: the pytest suite against the build tree --------------------------------------------
if(SKEIN_BUILD_TESTS)
  execute_process(COMMAND ${Python3_EXECUTABLE} -c "import pytest, numpy" RESULT_VARIABLE SKEIN_PYTEST_MISSING
                  OUTPUT_QUIET ERROR_QUIET)
  if(SKEIN_PYTEST_MISSING)
    message(FATAL_ERROR "${Python3_EXECUTABLE} has no pytest or numpy: install python3-pytest and python3-numpy "
                        "(scripts/setup.sh does), or configure with -DSKEIN_BUILD_PYTHON=OFF")
  endif()
  # Two labels as the C++ suite's: the Monte Carlo tests (pytest marker `statistical`) and the rest.
  foreach(label unit statistical)
    if(label STREQUAL unit)
      set(marker "not statistical")
    else()
      set(marker statistical)
    endif()
    add_test(NAME python_${label}
             COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider -m ${marker} ${CMAKE_CURRENT_SOURCE_DIR}/tests)
    set_tests_properties(python_${label} PROPERTIES LABELS ${label} TIMEOUT 300
                         ENVIRONMENT "PYTHONPATH=${SKEIN_PYTHON_BUILD_DIR};SKEIN_SOURCE_DIR=${PROJECT_SOURCE_DIR};SKEIN_CLI=$<TARGET_FILE:skein_cli>")
  endforeach()
endif()
