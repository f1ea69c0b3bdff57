find_package(GTest REQUIRED)
include(GoogleTest)
# One test program per module folder (tests/<module>/ mirrors src/<module>/; tests/apps/ the
# command line), each test labelled with its module and with `fast` or `slow`
# (test_properties.cmake): `ctest -L physics`, `ctest -L fast`.
set(SABIOM_TEST_MODULES tissue physics rig io render analysis apps)
# What every test program compiles and links with (one place: a precompiled header is used only
# with the definitions, options and code model it was made with).
add_library(sabiom_test_settings INTERFACE)
target_link_libraries(sabiom_test_settings INTERFACE sabiom nlohmann_json::nlohmann_json
  GTest::gtest GTest::gtest_main OpenMP::OpenMP_CXX sabiom_cholmod)
# -O1: a test's own code is glue around the library (built at the build type's level), and
# compiles faster at it (docs/BENCHMARKS.md, CI).
target_compile_options(sabiom_test_settings INTERFACE ${SABIOM_WARNINGS} -O1)
# tests/ for the shared fixtures; src/ for the internal headers (physics/supernodal_solve.hpp,
# io/tinygltf.hpp) and CHOLMOD, for the tests of the library's internals.
target_include_directories(sabiom_test_settings INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}
  ${PROJECT_SOURCE_DIR}/src)
target_compile_definitions(sabiom_test_settings INTERFACE
  SABIOM_CLI="$<TARGET_FILE:sabiom_cli>"
  SABIOM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  SABIOM_PROJECT_VERSION="${PROJECT_VERSION}"
  SABIOM_TEST_TMP="${CMAKE_CURRENT_BINARY_DIR}/tmp")
# The headers every test file parses (GoogleTest, Eigen, JSON, the model), parsed once for all the
# test programs. No -fPIC / -fPIE from CMake on it or on them: the compiler's default code model
# (PIE on Debian) for both.
add_library(sabiom_test_pch OBJECT ${CMAKE_CURRENT_SOURCE_DIR}/pch.cpp)
target_link_libraries(sabiom_test_pch PRIVATE sabiom_test_settings)
set_target_properties(sabiom_test_pch PROPERTIES POSITION_INDEPENDENT_CODE OFF)
target_precompile_headers(sabiom_test_pch PRIVATE
  <gtest/gtest.h> <nlohmann/json.hpp> <Eigen/Core> <Eigen/Sparse>
  <sabiom/physics/simulator.hpp> <sabiom/rig/rig.hpp> <sabiom/tissue/tissue.hpp>
  <sabiom/tissue/face.hpp> <algorithm> <cmath> <filesystem> <map> <memory> <string> <vector>)
# Under the sanitizers Mesa's llvmpipe renders on the calling thread (LP_NUM_THREADS=0): with its
# worker threads alive at exit, LeakSanitizer's stop-the-world tracer crashes in most runs of a
# rendering process ("Tracer caught signal 11"); the pictures are the same either way.
set(_sabiom_test_env)
if(SABIOM_SANITIZE)
  set(_sabiom_test_env ENVIRONMENT LP_NUM_THREADS=0)
endif()
foreach(module IN LISTS SABIOM_TEST_MODULES)
  set(target sabiom_tests_${module})
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/*.cpp)
  add_executable(${target} ${sources})
  target_link_libraries(${target} PRIVATE sabiom_test_settings)
  target_precompile_headers(${target} REUSE_FROM sabiom_test_pch)
  # One translation unit per program: its files share GoogleTest's, Eigen's and JSON's template
  # instances, compiled once.
  set_target_properties(${target} PROPERTIES POSITION_INDEPENDENT_CODE OFF UNITY_BUILD ON
    UNITY_BUILD_BATCH_SIZE 0)
  # The tests run the command line: linking them waits for it, compiling them does not
  # (add_dependencies would hold every test object back until the CLI is linked).
  set_property(TARGET ${target} APPEND PROPERTY LINK_DEPENDS $<TARGET_FILE:sabiom_cli>)
  gtest_discover_tests(${target} DISCOVERY_TIMEOUT 60 TEST_LIST sabiom_tests_${module}_list
    PROPERTIES TIMEOUT 900 ${_sabiom_test_env})
endforeach()
# The physics layer alone (the layering's check): a program linked against sabiom::physics and
# nothing above it builds a tissue, a model and its muscles, and steps a smile.
add_executable(sabiom_physics_alone physics/alone/physics_alone.cpp)
target_compile_options(sabiom_physics_alone PRIVATE ${SABIOM_WARNINGS})
target_link_libraries(sabiom_physics_alone PRIVATE sabiom::physics)
add_test(NAME Layers.PhysicsAloneStepsASmile COMMAND sabiom_physics_alone)
# Each layer's archive holds no symbol of the libraries above it, and no header includes a
# header of a higher layer.
add_test(NAME Layers.ArchivesAndHeadersKeepTheirLayers
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/layers_test.sh ${PROJECT_SOURCE_DIR}
    $<TARGET_FILE:sabiom_core> $<TARGET_FILE:sabiom_tissue> $<TARGET_FILE:sabiom_physics>
    $<TARGET_FILE:sabiom_rig> $<TARGET_FILE:sabiom_io> $<TARGET_FILE:sabiom_render>
    $<TARGET_FILE:sabiom_analysis>)
set_tests_properties(Layers.PhysicsAloneStepsASmile Layers.ArchivesAndHeadersKeepTheirLayers
  PROPERTIES LABELS "fast;layers" ${_sabiom_test_env})
# Costs, labels of the discovered tests (read by ctest after discovery).
set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${CMAKE_CURRENT_SOURCE_DIR}/test_properties.cmake)
# The installed package used by a project outside the tree (find_package, the README example);
# not under the sanitizers, whose runtime the consumer would have to link.
if(NOT SABIOM_SANITIZE)
  add_test(NAME Install.ConsumerProjectBuildsAndRunsTheReadmeExample
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install_test.sh ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}
      ${CMAKE_CURRENT_BINARY_DIR}/tmp/install $<$<BOOL:${SABIOM_PYTHON}>:${Python_EXECUTABLE}>)
  set_tests_properties(Install.ConsumerProjectBuildsAndRunsTheReadmeExample PROPERTIES
    LABELS slow COST 40)
endif()
