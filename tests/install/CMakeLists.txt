# `install`: installs this build into a fresh prefix, builds and runs a consumer project that
# finds skein with find_package(skein CONFIG), and runs the installed CLI from elsewhere.
set(SKEIN_CONSUMER_SANITIZE_FLAGS "")
if(SKEIN_SANITIZE)
  # The consumer loads a sanitized libskein: it is compiled and linked with the same sanitizers.
  # Linking alone is not enough: under ASan Eigen picks its own aligned allocator
  # (__SANITIZE_ADDRESS__), so a matrix allocated in the library and freed in an uninstrumented
  # consumer would not match.
  set(SKEIN_CONSUMER_SANITIZE_FLAGS "-fsanitize=address,undefined")
endif()
add_test(NAME install_consumer
         COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR} -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/work
                 -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
                 -DCONSUMER_DIR=${CMAKE_CURRENT_SOURCE_DIR}/consumer -DGENERATOR=${CMAKE_GENERATOR}
                 -DCXX_COMPILER=${CMAKE_CXX_COMPILER} -DBUILD_TYPE=${CMAKE_BUILD_TYPE}
                 -DSANITIZE_FLAGS=${SKEIN_CONSUMER_SANITIZE_FLAGS} -DAVX2=${SKEIN_AVX2}
                 -DPYTHON=$<$<TARGET_EXISTS:skein_python>:${Python3_EXECUTABLE}> -DPYTHON_SITE=${SKEIN_PYTHON_INSTALL_DIR}
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/install_test.cmake)
set_tests_properties(install_consumer PROPERTIES LABELS install)
