# Driver of the `install_consumer` test (cmake -P). Inputs: BUILD_DIR (a built skein), WORK_DIR
# (scratch, emptied first), SOURCE_DIR (skein's sources), CONSUMER_DIR, GENERATOR, CXX_COMPILER,
# BUILD_TYPE, SANITIZE_FLAGS, AVX2 (the build's SKEIN_AVX2), PYTHON (the interpreter of the
# Python package; empty when it is not built), PYTHON_SITE (its install directory, relative to the
# prefix or absolute).
#  1. cmake --install BUILD_DIR into WORK_DIR/prefix; the layout holds exactly what is promised.
#  2. The consumer project configures against that prefix alone, builds and runs; its CRLB
#     agrees with the installed CLI's.
#  3. The installed CLI, run from another working directory with no data overrides, finds the
#     installed scenarios and plotting script — also after the prefix is moved elsewhere.
#  4. The installed Python package imports from the installed site directory alone (its extension
#     finds the installed libskein) and computes the CLI's bound.
cmake_minimum_required(VERSION 3.25)

function(run_checked)
  cmake_parse_arguments(R "" "WORKING_DIRECTORY;OUTPUT;EXPECT" "COMMAND" ${ARGN})
  if(NOT DEFINED R_EXPECT)
    set(R_EXPECT 0)
  endif()
  execute_process(COMMAND ${R_COMMAND} WORKING_DIRECTORY ${R_WORKING_DIRECTORY}
                  RESULT_VARIABLE code OUTPUT_VARIABLE out ERROR_VARIABLE out)
  if(NOT code STREQUAL R_EXPECT)
    list(JOIN R_COMMAND " " cmd)
    message(FATAL_ERROR "`${cmd}` exited ${code}, expected ${R_EXPECT}:\n${out}")
  endif()
  if(R_OUTPUT)
    set(${R_OUTPUT} "${out}" PARENT_SCOPE)
  endif()
endfunction()

function(expect_contains text needle what)
  string(FIND "${text}" "${needle}" at)
  if(at EQUAL -1)
    message(FATAL_ERROR "${what}: expected to find '${needle}' in:\n${text}")
  endif()
endfunction()

file(REMOVE_RECURSE ${WORK_DIR})
set(prefix ${WORK_DIR}/prefix)
set(elsewhere ${WORK_DIR}/elsewhere)  # a working directory unrelated to any skein tree
file(MAKE_DIRECTORY ${elsewhere})
# The CLI must find its data by itself: no overrides from the caller's environment.
set(clean_env ${CMAKE_COMMAND} -E env --unset=SKEIN_SCENARIOS --unset=SKEIN_PYTHON)

# 1. Install and check the layout.
run_checked(COMMAND ${CMAKE_COMMAND} --install ${BUILD_DIR} --prefix ${prefix} WORKING_DIRECTORY ${WORK_DIR})
foreach(f include/skein/skein.h include/skein/bounds/crlb.h include/skein/io/scenario.h bin/skein
          share/skein/skein_plot.py share/skein/scenarios/paper-localization.yaml
          share/skein/scenarios/paper-formation-los.yaml lib/cmake/skein/skeinConfig.cmake
          lib/cmake/skein/skeinConfigVersion.cmake lib/cmake/skein/skeinTargets.cmake)
  if(NOT EXISTS ${prefix}/${f})
    message(FATAL_ERROR "not installed: ${prefix}/${f}")
  endif()
endforeach()
# The umbrella header includes every installed header.
file(READ ${prefix}/include/skein/skein.h umbrella)
file(GLOB_RECURSE headers RELATIVE ${prefix}/include ${prefix}/include/skein/*.h)
foreach(h ${headers})
  if(NOT h STREQUAL "skein/skein.h" AND NOT umbrella MATCHES "#include \"${h}\"")
    message(FATAL_ERROR "${prefix}/include/skein/skein.h does not include ${h}")
  endif()
endforeach()
file(GLOB libs ${prefix}/lib/libskein.*)
if(NOT libs)
  message(FATAL_ERROR "no libskein installed in ${prefix}/lib")
endif()
# Internal headers stay in src/.
foreach(f linalg/sparse.h bounds/fisher.h estimation/localizer_internal.h)
  if(EXISTS ${prefix}/include/skein/${f} OR EXISTS ${prefix}/include/${f})
    message(FATAL_ERROR "internal header installed: ${f}")
  endif()
endforeach()

# 2. The consumer: configured with the prefix as its only hint (no package registry).
set(consumer_build ${WORK_DIR}/consumer-build)
run_checked(COMMAND ${CMAKE_COMMAND} -S ${CONSUMER_DIR} -B ${consumer_build} -G ${GENERATOR}
                    -DCMAKE_CXX_COMPILER=${CXX_COMPILER} -DCMAKE_BUILD_TYPE=${BUILD_TYPE}
                    -DCMAKE_PREFIX_PATH=${prefix} -DCMAKE_FIND_USE_PACKAGE_REGISTRY=OFF
                    "-DCMAKE_CXX_FLAGS=${SANITIZE_FLAGS}" "-DCMAKE_EXE_LINKER_FLAGS=${SANITIZE_FLAGS}" -DCMAKE_EXPORT_COMPILE_COMMANDS=ON
            WORKING_DIRECTORY ${WORK_DIR} OUTPUT configure_out)
expect_contains("${configure_out}" "from ${prefix}/lib/cmake/skein" "consumer's find_package")
run_checked(COMMAND ${CMAKE_COMMAND} --build ${consumer_build} WORKING_DIRECTORY ${WORK_DIR} OUTPUT build_out)
# Compiled against the installed headers only, and for the architecture skein was built for.
file(READ ${consumer_build}/compile_commands.json commands)
foreach(dir ${SOURCE_DIR}/include ${SOURCE_DIR}/src)
  string(FIND "${commands}" "${dir}" leaked)
  if(NOT leaked EQUAL -1)
    message(FATAL_ERROR "the consumer's build refers to skein's ${dir}")
  endif()
endforeach()
string(FIND "${commands}" "-march=x86-64-v3" march)
if(AVX2 AND march EQUAL -1)
  message(FATAL_ERROR "skein was built with SKEIN_AVX2 but the consumer is not compiled for x86-64-v3")
elseif(NOT AVX2 AND NOT march EQUAL -1)
  message(FATAL_ERROR "skein was built for the x86-64 baseline but the consumer is compiled for x86-64-v3")
endif()
expect_contains("${configure_out}" "SKEIN_AVX2=${AVX2}" "the package's SKEIN_AVX2")

# The installed CLI from another directory, and the consumer: the same bound to the last bit.
set(scenario ${prefix}/share/skein/scenarios/paper-localization.yaml)
run_checked(COMMAND ${clean_env} ${prefix}/bin/skein crlb ${scenario} --json - WORKING_DIRECTORY ${elsewhere}
            OUTPUT crlb_json)
string(JSON cli_rmse GET "${crlb_json}" rmse_m)
run_checked(COMMAND ${consumer_build}/consumer ${cli_rmse} WORKING_DIRECTORY ${elsewhere} OUTPUT consumer_out)
expect_contains("${consumer_out}" "uavs 9, rmse_m" "consumer's bound")
expect_contains("${consumer_out}" "bad scenario: <bad>" "consumer's InputError")

# 4. The installed Python package, imported from another directory with the site directory as its
#    only path: its version, and the bound of the installed CLI.
if(PYTHON)
  if(IS_ABSOLUTE ${PYTHON_SITE})
    message(FATAL_ERROR "SKEIN_PYTHON_INSTALL_DIR ${PYTHON_SITE} is absolute: the test installs into a temporary prefix")
  endif()
  set(site ${prefix}/${PYTHON_SITE})
  foreach(f skein/__init__.py skein/__init__.pyi)
    if(NOT EXISTS ${site}/${f})
      message(FATAL_ERROR "not installed: ${site}/${f}")
    endif()
  endforeach()
  # A script file: a `;` in a -c argument would split it into a CMake list.
  file(WRITE ${WORK_DIR}/import_skein.py "import sys\nimport skein\nprint(skein.__version__)\nprint(skein.__file__)\n"
       "rmse = skein.scenario_crlb(skein.load_scenario(sys.argv[1])).rmse_m\n"
       "print('the CLI bound' if rmse == float(sys.argv[2]) else f'another bound {rmse!r}')\n"
       "print(*sorted({l.split()[-1] for l in open('/proc/self/maps') if 'libskein' in l}))\n")
  run_checked(COMMAND ${CMAKE_COMMAND} -E env --unset=LD_LIBRARY_PATH PYTHONPATH=${site}
                      ${PYTHON} ${WORK_DIR}/import_skein.py ${scenario} ${cli_rmse}
              WORKING_DIRECTORY ${elsewhere} OUTPUT python_out)
  expect_contains("${python_out}" "${site}/skein/__init__.py" "the installed Python package")
  expect_contains("${python_out}" "${prefix}/lib/libskein" "the installed extension's libskein")
  expect_contains("${python_out}" "the CLI bound" "the installed Python package's bound")
  string(REGEX MATCH "^[0-9.]+" python_version "${python_out}")
  if(NOT python_version)
    message(FATAL_ERROR "the installed Python package printed no version:\n${python_out}")
  endif()
  message(STATUS "installed Python package: skein ${python_version}")
endif()

# 3. The installed CLI finds its data by itself.
# reproduce reads scenario_dir()/paper-localization.yaml and plots with skein_plot.py.
run_checked(COMMAND ${clean_env} ${prefix}/bin/skein reproduce --only fig4 --out ${WORK_DIR}/out
            WORKING_DIRECTORY ${elsewhere})
foreach(f report.md fig4_ellipses.csv fig4_ellipses.png)
  if(NOT EXISTS ${WORK_DIR}/out/${f})
    message(FATAL_ERROR "installed `skein reproduce --only fig4` did not write ${f}")
  endif()
endforeach()

# Moved as a whole, the tree still works, and the data it reads is the moved tree's: a broken
# installed scenario and a failing installed plotting script are reported by their paths.
set(moved ${WORK_DIR}/moved)
file(RENAME ${prefix} ${moved})
run_checked(COMMAND ${clean_env} ${moved}/bin/skein crlb ${moved}/share/skein/scenarios/paper-localization.yaml
            WORKING_DIRECTORY ${elsewhere})
file(WRITE ${moved}/share/skein/skein_plot.py "import sys\nsys.exit(3)\n")
run_checked(COMMAND ${clean_env} ${moved}/bin/skein reproduce --only fig4 --out ${WORK_DIR}/out2
            WORKING_DIRECTORY ${elsewhere} EXPECT 1 OUTPUT plot_out)
expect_contains("${plot_out}" "${moved}/share/skein/skein_plot.py" "the installed plotting script")
file(WRITE ${moved}/share/skein/scenarios/paper-localization.yaml "uavs: [\n")
run_checked(COMMAND ${clean_env} ${moved}/bin/skein reproduce --only fig4 --no-plots --out ${WORK_DIR}/out2
            WORKING_DIRECTORY ${elsewhere} EXPECT 2 OUTPUT scenario_out)
expect_contains("${scenario_out}" "${moved}/share/skein/scenarios/paper-localization.yaml" "the installed scenario")

file(REMOVE_RECURSE ${WORK_DIR})
message(STATUS "installed skein: layout, consumer (RMSE ${cli_rmse} m) and CLI checked")
