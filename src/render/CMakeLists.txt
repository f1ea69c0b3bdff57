# Pictures, movies and plots: PNG images (libpng), OpenGL 3.3 on EGL (libepoxy, headless Mesa),
# MP4 (libav*), SVG plots, the viewer's scripts.
sabiom_add_module(render DEPENDS sabiom::rig)
# Full library paths: exported as such (LINK_ONLY) for static consumers of the installed package.
target_link_libraries(sabiom_render PRIVATE ${PNG_LIBRARIES} ${EPOXY_LIBRARY} ${LIBAV_LINK_LIBRARIES}
  ${CMAKE_DL_LIBS})
target_include_directories(sabiom_render PRIVATE ${PNG_INCLUDE_DIRS} ${EPOXY_INCLUDE_DIR}
  ${LIBAV_INCLUDE_DIRS})
