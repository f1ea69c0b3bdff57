# Photographs: dlib's 68 landmarks, the mouth's shape against a rendered face, the fit of the
# muscle activations to a photograph.
sabiom_add_module(analysis DEPENDS sabiom::render)
target_link_libraries(sabiom_analysis PRIVATE ${DLIB_LINK_LIBRARIES} ${DLIB_LDFLAGS_OTHER})
target_include_directories(sabiom_analysis SYSTEM PRIVATE ${DLIB_INCLUDE_DIRS})
