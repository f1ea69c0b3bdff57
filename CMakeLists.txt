cmake_minimum_required(VERSION 3.20)
project(sabiom VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SABIOM_BUILD_TESTS "Build the tests" ON)
option(SABIOM_BUILD_BENCH "Build the benchmarks" ON)
option(SABIOM_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
# The Python module (pybind11, docs/PYTHON.md) for the system python, /usr/bin/python3 when it
# exists (a python3 earlier on PATH, e.g. pyenv's, may lack numpy and Debian's packages). Off
# under the sanitizers: python would have to preload their runtime.
if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "The python the module is built for")
endif()
set(PYBIND11_FINDPYTHON ON)
find_package(pybind11 2.6 CONFIG QUIET)
if(pybind11_FOUND AND NOT SABIOM_SANITIZE)
  set(_sabiom_python_default ON)
else()
  set(_sabiom_python_default OFF)
endif()
option(SABIOM_PYTHON "Build the Python module (pybind11)" ${_sabiom_python_default})
# A build folder of libFuzzer targets (fuzz/, clang only) instead of the library and its programs.
option(SABIOM_FUZZ "Build only the fuzz targets of the readers (clang, libFuzzer)" OFF)
# In a clang build under the sanitizers, the fuzz targets come with the library: its readers
# compiled with libFuzzer's coverage, so that the tests and the fuzzers share one build.
if(SABIOM_SANITIZE AND CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  set(_sabiom_fuzz_targets_default ON)
else()
  set(_sabiom_fuzz_targets_default OFF)
endif()
option(SABIOM_FUZZ_TARGETS "Build the readers' fuzz targets with the library (clang, sanitizers)"
       ${_sabiom_fuzz_targets_default})
# -march=native: the vector units of the CPU that builds it (AVX2 and FMA instead of x86-64's
# SSE2; AVX-512 stays off: GCC 12 reports maybe-uninitialized false positives in Eigen's AVX-512
# reductions, and 512-bit vectors gain nothing; docs/BENCHMARKS.md, one second of motion). Turn it
# off for binaries that must run on other CPUs. Results stay bit-identical across runs and thread
# counts on one build, but may differ in the last bits between builds with and without.
option(SABIOM_NATIVE "Optimise for the CPU that builds it (-march=native)" ON)

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(OpenMP REQUIRED)

# SuiteSparse/CHOLMOD has no CMake config on Debian 12: find it by path.
find_path(CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse REQUIRED)
find_library(CHOLMOD_LIBRARY cholmod REQUIRED)
find_library(SUITESPARSE_CONFIG_LIBRARY suitesparseconfig REQUIRED)
add_library(sabiom_cholmod INTERFACE)
target_include_directories(sabiom_cholmod INTERFACE ${CHOLMOD_INCLUDE_DIR})
target_link_libraries(sabiom_cholmod INTERFACE ${CHOLMOD_LIBRARY} ${SUITESPARSE_CONFIG_LIBRARY})
# Images and rendering: libpng, and libepoxy for OpenGL 3.3 core and EGL (headless Mesa llvmpipe).
find_package(PNG REQUIRED)
find_path(EPOXY_INCLUDE_DIR epoxy/gl.h REQUIRED)
find_library(EPOXY_LIBRARY epoxy REQUIRED)
# Movies: libav (FFmpeg) for MP4 (H.264 through libx264, else MPEG-4 part 2).
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBAV REQUIRED libavformat libavcodec libswscale libavutil)
# Faces in photographs: dlib (Debian's libdlib-dev, built with PNG and JPEG support; its
# 68-point model comes from libdlib-data).
pkg_check_modules(DLIB REQUIRED dlib-1)

set(SABIOM_WARNINGS -Wall -Wextra -Wpedantic)
# The CI builds with warnings as errors (scripts/setup.sh test with CI=true).
option(SABIOM_WERROR "Treat the project's compiler warnings as errors" OFF)
if(SABIOM_WERROR)
  list(APPEND SABIOM_WARNINGS -Werror)
endif()
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  # GCC 12 reports -Wrestrict false positives inside std::string concatenation (GCC bug 105329).
  list(APPEND SABIOM_WARNINGS -Wno-restrict)
endif()
if(SABIOM_SANITIZE AND CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  # The sanitizers' checks keep clang from vectorising the `omp simd` loops, which it reports.
  list(APPEND SABIOM_WARNINGS -Wno-pass-failed)
endif()
if(SABIOM_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

if(SABIOM_FUZZ)
  add_subdirectory(fuzz)
  return()
endif()

# The library, one target per layer (docs/ARCHITECTURE.md): each links only what its layer needs
# and the layers below it; sabiom::sabiom is all of them.
include(cmake/SabiomModule.cmake)
add_subdirectory(src/core)
add_subdirectory(src/tissue)
add_subdirectory(src/physics)
add_subdirectory(src/rig)
add_subdirectory(src/io)
add_subdirectory(src/render)
add_subdirectory(src/analysis)
add_library(sabiom INTERFACE)
add_library(sabiom::sabiom ALIAS sabiom)
target_link_libraries(sabiom INTERFACE sabiom_core sabiom_tissue sabiom_physics sabiom_rig
  sabiom_io sabiom_render sabiom_analysis)

file(GLOB SABIOM_APP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/apps/sabiom/*.cpp)
add_executable(sabiom_cli ${SABIOM_APP_SOURCES})
set_target_properties(sabiom_cli PROPERTIES OUTPUT_NAME sabiom)
target_compile_options(sabiom_cli PRIVATE ${SABIOM_WARNINGS})
target_link_libraries(sabiom_cli PRIVATE sabiom nlohmann_json::nlohmann_json CLI11::CLI11)
# The interactive viewer (`sabiom view`): GLFW 3.3 and Dear ImGui (Debian's static libimgui.a,
# which holds the GLFW and OpenGL 3 backends), drawn with OpenGL through libepoxy.
pkg_check_modules(VIEWER REQUIRED IMPORTED_TARGET glfw3 imgui)
target_link_libraries(sabiom_cli PRIVATE PkgConfig::VIEWER ${EPOXY_LIBRARY} ${CMAKE_DL_LIBS})
target_include_directories(sabiom_cli PRIVATE ${EPOXY_INCLUDE_DIR})
# One translation unit: every command includes CLI11 2.1, whose header defines its validators as
# objects with dynamic initialisers, compiled again in each file that includes it.
set_target_properties(sabiom_cli PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)

install(TARGETS sabiom EXPORT sabiomTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS sabiom_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/sabiom DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY data/ DESTINATION ${CMAKE_INSTALL_DATADIR}/sabiom)
install(EXPORT sabiomTargets NAMESPACE sabiom:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/sabiom)
configure_package_config_file(cmake/sabiomConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/sabiomConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/sabiom)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/sabiomConfigVersion.cmake
  COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/sabiomConfig.cmake
  ${CMAKE_CURRENT_BINARY_DIR}/sabiomConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/sabiom)

if(SABIOM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
  add_subdirectory(examples)
endif()
if(SABIOM_PYTHON)
  if(NOT pybind11_FOUND)
    message(FATAL_ERROR "SABIOM_PYTHON: pybind11 not found (Debian: pybind11-dev python3-pybind11)")
  endif()
  add_subdirectory(python)
endif()

if(SABIOM_BUILD_BENCH AND NOT SABIOM_SANITIZE)
  add_subdirectory(bench)
endif()

if(SABIOM_FUZZ_TARGETS)
  if(NOT SABIOM_SANITIZE OR NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "SABIOM_FUZZ_TARGETS needs clang and SABIOM_SANITIZE=ON")
  endif()
  # Coverage for libFuzzer in the readers alone: the physics the tests run stays uninstrumented.
  set(_sabiom_readers core/error core/mesh io/mesh_io io/face_io tissue/face io/mediapipe
      io/protobuf render/image io/export_pc2 rig/rig tissue/teeth rig/expression
      render/view_script analysis/photo)
  list(TRANSFORM _sabiom_readers PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/src/)
  list(TRANSFORM _sabiom_readers APPEND .cpp)
  set_source_files_properties(${_sabiom_readers} TARGET_DIRECTORY sabiom_core sabiom_tissue
    sabiom_rig sabiom_io sabiom_render sabiom_analysis PROPERTIES
    COMPILE_OPTIONS -fsanitize=fuzzer-no-link)
  add_subdirectory(fuzz)
endif()
