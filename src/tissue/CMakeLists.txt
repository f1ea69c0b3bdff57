# The face surface, its subdivision, the layered tissue built over it and the teeth: geometry.
sabiom_add_module(tissue DEPENDS sabiom::core)
