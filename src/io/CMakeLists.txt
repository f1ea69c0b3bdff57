# The readers (MediaPipe's package, OBJ/PLY/glTF meshes, landmarks) and the exports (glTF, OBJ,
# PC2): tinygltf and nlohmann_json, both header-only.
sabiom_add_module(io DEPENDS sabiom::rig)
target_link_libraries(sabiom_io PRIVATE $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>)
