find_package(GTest REQUIRED)
include(GoogleTest)
file(GLOB SABIOM_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(sabiom_tests ${SABIOM_TEST_SOURCES})
target_compile_options(sabiom_tests PRIVATE ${SABIOM_WARNINGS})
target_link_libraries(sabiom_tests PRIVATE sabiom nlohmann_json::nlohmann_json GTest::gtest GTest::gtest_main OpenMP::OpenMP_CXX)
target_compile_definitions(sabiom_tests PRIVATE
  SABIOM_CLI="$<TARGET_FILE:sabiom_cli>"
  SABIOM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  SABIOM_PROJECT_VERSION="${PROJECT_VERSION}"
  SABIOM_TEST_TMP="${CMAKE_CURRENT_BINARY_DIR}/tmp")
# The tests run the command line: linking them waits for it, compiling them does not
# (add_dependencies would hold every test object back until the CLI is linked).
set_property(TARGET sabiom_tests APPEND PROPERTY LINK_DEPENDS $<TARGET_FILE:sabiom_cli>)
# The headers every test file parses (GoogleTest, Eigen, JSON, the model), parsed once.
target_precompile_headers(sabiom_tests PRIVATE
  <gtest/gtest.h> <nlohmann/json.hpp> <Eigen/Core> <Eigen/Sparse>
  <sabiom/simulator.hpp> <sabiom/rig.hpp> <sabiom/tissue.hpp> <sabiom/face.hpp>
  <algorithm> <cmath> <filesystem> <map> <memory> <string> <vector>)
# Under the sanitizers Mesa's llvmpipe renders on the calling thread (LP_NUM_THREADS=0): with its
# worker threads alive at exit, LeakSanitizer's stop-the-world tracer crashes in most runs of a
# rendering process ("Tracer caught signal 11"); the pictures are the same either way.
set(_sabiom_test_env)
if(SABIOM_SANITIZE)
  set(_sabiom_test_env ENVIRONMENT LP_NUM_THREADS=0)
endif()
gtest_discover_tests(sabiom_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 900 ${_sabiom_test_env})
# Costs, processor counts and labels of the discovered tests (read by ctest after discovery).
set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${CMAKE_CURRENT_SOURCE_DIR}/test_properties.cmake)
# Internal headers of src/ (supernodal_solve.hpp) and CHOLMOD, for the tests of src/ internals.
target_include_directories(sabiom_tests PRIVATE ${PROJECT_SOURCE_DIR}/src ${CHOLMOD_INCLUDE_DIR})
target_link_libraries(sabiom_tests PRIVATE sabiom_cholmod)
# The installed package used by a project outside the tree (find_package, the README example);
# not under the sanitizers, whose runtime the consumer would have to link.
if(NOT SABIOM_SANITIZE)
  add_test(NAME Install.ConsumerProjectBuildsAndRunsTheReadmeExample
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install_test.sh ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}
      ${CMAKE_CURRENT_BINARY_DIR}/tmp/install $<$<BOOL:${SABIOM_PYTHON}>:${Python_EXECUTABLE}>)
  set_tests_properties(Install.ConsumerProjectBuildsAndRunsTheReadmeExample PROPERTIES
    LABELS slow COST 40)
endif()
