# renderer: cameras and LOD/ROI selection (today), OSMesa rendering (issue 7).
add_library(ooc_renderer camera.cpp lod.cpp)
add_library(ooc::renderer ALIAS ooc_renderer)
target_include_directories(ooc_renderer PUBLIC ${OOC_INCLUDE_ROOT})
target_link_libraries(ooc_renderer PUBLIC ooc::core)
ooc_set_warnings(ooc_renderer)
