# ooc core: errors, byte I/O, streaming mesh readers and writer, memory accounting, the procedural
# generator, mesh statistics.
add_library(ooc_core
  container.cpp
  page_cache.cpp
  error.cpp
  io.cpp
  memory.cpp
  mesh_io.cpp
  mesh_stats.cpp
  obj_reader.cpp
  ply_reader.cpp
  progress.cpp
  spill.cpp
  surface_distance.cpp
  synth.cpp
)
add_library(ooc::core ALIAS ooc_core)
target_include_directories(ooc_core PUBLIC ${OOC_INCLUDE_ROOT})
target_link_libraries(ooc_core PUBLIC TBB::tbb Threads::Threads PRIVATE PkgConfig::LZ4 PkgConfig::XXHASH)
ooc_set_warnings(ooc_core)
