# sabiom_add_module(NAME [DEPENDS target...]): the library target sabiom_NAME (alias sabiom::NAME,
# exported as sabiom::NAME) of every .cpp in the calling folder, src/NAME/. Its public headers are
# include/sabiom/NAME/; the internal headers of src/ are reached as "NAME/header.hpp". DEPENDS are
# the layers below it, linked publicly (their headers appear in this layer's headers).

if(SABIOM_NATIVE)
  include(CheckCXXCompilerFlag)
  check_cxx_compiler_flag("-march=native -mno-avx512f" SABIOM_HAS_MARCH_NATIVE)
  if(NOT SABIOM_HAS_MARCH_NATIVE)
    message(WARNING "SABIOM_NATIVE: ${CMAKE_CXX_COMPILER_ID} does not take -march=native; building for the generic CPU")
  endif()
endif()

function(sabiom_add_module name)
  cmake_parse_arguments(PARSE_ARGV 1 ARG "" "" "DEPENDS")
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
  set(target sabiom_${name})
  add_library(${target} ${sources})
  add_library(sabiom::${name} ALIAS ${target})
  set_target_properties(${target} PROPERTIES EXPORT_NAME ${name})
  target_include_directories(${target} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
    PRIVATE ${PROJECT_SOURCE_DIR}/src)
  target_link_libraries(${target} PUBLIC ${ARG_DEPENDS})
  target_compile_options(${target} PRIVATE ${SABIOM_WARNINGS})
  # sqrt without errno, and floating-point operations that may be computed on both sides of a
  # selection, so that loops with sqrt and selections vectorise (the spring forces). Neither
  # changes a result: nothing here reads errno or traps floating-point exceptions (NaN and
  # infinity are found by value, Simulator's checks).
  target_compile_options(${target} PRIVATE -fno-math-errno -fno-trapping-math)
  if(SABIOM_HAS_MARCH_NATIVE)
    # PUBLIC: everything that includes the headers must agree on Eigen's vector alignment.
    target_compile_options(${target} PUBLIC -march=native -mno-avx512f)
  endif()
  install(TARGETS ${target} EXPORT sabiomTargets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
endfunction()
