find_package(GTest REQUIRED)
include(GoogleTest)
file(GLOB SABIOM_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(sabiom_tests ${SABIOM_TEST_SOURCES})
target_compile_options(sabiom_tests PRIVATE ${SABIOM_WARNINGS})
target_link_libraries(sabiom_tests PRIVATE sabiom nlohmann_json::nlohmann_json GTest::gtest GTest::gtest_main OpenMP::OpenMP_CXX)
target_compile_definitions(sabiom_tests PRIVATE
  SABIOM_CLI="$<TARGET_FILE:sabiom_cli>"
  SABIOM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  SABIOM_TEST_TMP="${CMAKE_CURRENT_BINARY_DIR}/tmp")
add_dependencies(sabiom_tests sabiom_cli)
gtest_discover_tests(sabiom_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 900)
# Internal headers of src/ (supernodal_solve.hpp) and CHOLMOD, for the tests of src/ internals.
target_include_directories(sabiom_tests PRIVATE ${PROJECT_SOURCE_DIR}/src ${CHOLMOD_INCLUDE_DIR})
target_link_libraries(sabiom_tests PRIVATE sabiom_cholmod)
