# The muscles placed on a tissue, the expressions, playback, measures and stiffness probes.
sabiom_add_module(rig DEPENDS sabiom::physics)
# nlohmann_json is header-only and used by the sources only: kept out of the installed link
# interface, so that consumers of the package need not have it.
target_link_libraries(sabiom_rig PRIVATE $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>)
target_compile_definitions(sabiom_rig PRIVATE
  SABIOM_DATA_DIR="${CMAKE_INSTALL_FULL_DATADIR}/sabiom"
  SABIOM_SOURCE_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
