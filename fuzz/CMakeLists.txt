# libFuzzer targets, one per reader, under AddressSanitizer + UndefinedBehaviorSanitizer (clang).
# Two ways in: -DSABIOM_FUZZ=ON, a build folder of their own where nothing else of the project is
# built (fuzzing campaigns), or SABIOM_FUZZ_TARGETS, on by default in a clang sanitizer build of
# the whole project (the CI: one build for the tests and the fuzzers). scripts/fuzz.sh builds
# and runs them in either.
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "SABIOM_FUZZ needs clang (libFuzzer), not ${CMAKE_CXX_COMPILER_ID}: "
                      "configure with -DCMAKE_CXX_COMPILER=clang++-14")
endif()

if(SABIOM_FUZZ)
  # A fuzz-only build folder: the readers and what they link against, a fraction of the library,
  # every file with libFuzzer's coverage.
  set(SABIOM_FUZZ_SOURCES core/error core/mesh io/mesh_io io/face_io tissue/face io/mediapipe
      io/protobuf render/image io/export_pc2 rig/rig physics/model tissue/teeth rig/expression
      render/view_script render/render render/render_egl render/render_gl render/gl_targets)
  list(TRANSFORM SABIOM_FUZZ_SOURCES PREPEND ${PROJECT_SOURCE_DIR}/src/)
  list(TRANSFORM SABIOM_FUZZ_SOURCES APPEND .cpp)

  set(SABIOM_FUZZ_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=undefined
      -fno-omit-frame-pointer)
  add_library(sabiom_fuzz_lib STATIC ${SABIOM_FUZZ_SOURCES})
  target_include_directories(sabiom_fuzz_lib PUBLIC ${PROJECT_SOURCE_DIR}/include
    PRIVATE ${PROJECT_SOURCE_DIR}/src ${PNG_INCLUDE_DIRS} ${EPOXY_INCLUDE_DIR})
  target_compile_options(sabiom_fuzz_lib PRIVATE ${SABIOM_WARNINGS} -fno-math-errno
    -fno-trapping-math PUBLIC ${SABIOM_FUZZ_FLAGS} -fsanitize=fuzzer-no-link)
  target_compile_definitions(sabiom_fuzz_lib PRIVATE SABIOM_DATA_DIR="${CMAKE_INSTALL_FULL_DATADIR}/sabiom"
    SABIOM_SOURCE_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
  target_link_libraries(sabiom_fuzz_lib PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json
    ${PNG_LIBRARIES} ${EPOXY_LIBRARY})
  target_link_options(sabiom_fuzz_lib PUBLIC ${SABIOM_FUZZ_FLAGS})
  set(SABIOM_FUZZ_LINK sabiom_fuzz_lib)
  # Photographs: photo.cpp and dlib (its image loaders), for that target alone.
  set(SABIOM_FUZZ_EXTRA_fuzz_photo ${PROJECT_SOURCE_DIR}/src/analysis/photo.cpp)
  set(SABIOM_FUZZ_EXTRA_make_seeds ${PROJECT_SOURCE_DIR}/src/io/export_gltf.cpp)
else()
  # With the library (SABIOM_FUZZ_TARGETS): the sanitizer build's own library, whose readers
  # carry the coverage (top-level CMakeLists.txt).
  set(SABIOM_FUZZ_LINK sabiom nlohmann_json::nlohmann_json)
endif()

file(GLOB SABIOM_FUZZ_TARGETS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_*.cpp)
add_custom_target(sabiom_fuzz_all)
foreach(src ${SABIOM_FUZZ_TARGETS})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src} ${SABIOM_FUZZ_EXTRA_${name}})
  target_compile_options(${name} PRIVATE ${SABIOM_WARNINGS})
  target_link_libraries(${name} PRIVATE ${SABIOM_FUZZ_LINK})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  add_dependencies(sabiom_fuzz_all ${name})
endforeach()
target_include_directories(fuzz_photo SYSTEM PRIVATE ${DLIB_INCLUDE_DIRS})
target_link_libraries(fuzz_photo PRIVATE ${DLIB_LINK_LIBRARIES} ${DLIB_LDFLAGS_OTHER})

# The seeds that need the default face (scripts/fuzz.sh runs it): no fuzzer instrumentation.
add_executable(make_seeds make_seeds.cpp ${SABIOM_FUZZ_EXTRA_make_seeds})
target_compile_options(make_seeds PRIVATE ${SABIOM_WARNINGS})
target_link_libraries(make_seeds PRIVATE ${SABIOM_FUZZ_LINK})
add_executable(make_photo_seeds make_photo_seeds.cpp)
target_compile_options(make_photo_seeds PRIVATE ${SABIOM_WARNINGS})
target_include_directories(make_photo_seeds SYSTEM PRIVATE ${DLIB_INCLUDE_DIRS})
target_link_libraries(make_photo_seeds PRIVATE ${DLIB_LINK_LIBRARIES} ${DLIB_LDFLAGS_OTHER})
add_dependencies(sabiom_fuzz_all make_seeds make_photo_seeds)
