# Errors, vector types, triangle meshes and their topology, the version: Eigen only.
sabiom_add_module(core DEPENDS Eigen3::Eigen)
target_compile_definitions(sabiom_core PRIVATE SABIOM_VERSION="${PROJECT_VERSION}")
