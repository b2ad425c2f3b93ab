# renderer: cameras, LOD/ROI selection, offscreen OSMesa rendering to PNG, and the paging frame
# (select, read, decode with kernels/, draw).
find_package(PkgConfig REQUIRED)
pkg_check_modules(OSMESA REQUIRED IMPORTED_TARGET osmesa)  # PkgConfig::OSMESA; libOSMesa exports GL itself: no libGL
find_package(PNG REQUIRED)                                  # PNG::PNG

add_library(ooc_renderer camera.cpp lod.cpp render.cpp frame.cpp occlusion.cpp)
add_library(ooc::renderer ALIAS ooc_renderer)
target_include_directories(ooc_renderer PUBLIC ${OOC_INCLUDE_ROOT})
target_link_libraries(ooc_renderer PUBLIC ooc::core ooc::codec ooc::kernels PRIVATE PkgConfig::OSMESA PNG::PNG)
ooc_set_warnings(ooc_renderer)
