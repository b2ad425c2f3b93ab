# renderer: cameras, LOD/ROI selection, and offscreen OSMesa rendering to PNG.
find_package(PkgConfig REQUIRED)
pkg_check_modules(OSMESA REQUIRED IMPORTED_TARGET osmesa)  # PkgConfig::OSMESA; libOSMesa exports GL itself: no libGL
find_package(PNG REQUIRED)                                  # PNG::PNG

add_library(ooc_renderer camera.cpp lod.cpp render.cpp)
add_library(ooc::renderer ALIAS ooc_renderer)
target_include_directories(ooc_renderer PUBLIC ${OOC_INCLUDE_ROOT})
target_link_libraries(ooc_renderer PUBLIC ooc::core PRIVATE PkgConfig::OSMESA PNG::PNG)
ooc_set_warnings(ooc_renderer)
