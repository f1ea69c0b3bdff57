# The model, its force terms, muscle force dynamics and the time stepping: CHOLMOD and OpenMP.
sabiom_add_module(physics DEPENDS sabiom::tissue)
target_link_libraries(sabiom_physics PRIVATE $<BUILD_INTERFACE:sabiom_cholmod> OpenMP::OpenMP_CXX)
if(NOT BUILD_SHARED_LIBS)
  # Static consumers of the installed package need CHOLMOD too.
  target_link_libraries(sabiom_physics INTERFACE
    $<INSTALL_INTERFACE:${CHOLMOD_LIBRARY};${SUITESPARSE_CONFIG_LIBRARY}>)
endif()
