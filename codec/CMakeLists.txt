# codec: remesher, wavelets, quantization, entropy coding.
add_library(ooc_codec
  base_coder.cpp
  base_mesh.cpp
  boundary_curve.cpp
  coefficient_coder.cpp
  decimate.cpp
  lloyd.cpp
  model_coder.cpp
  model_remesh.cpp
  normal_offsets.cpp
  surface_fit.cpp
  patch_surface.cpp
  range_coder.cpp
  remesher.cpp
  subdivision.cpp
  detail_refit.cpp
  tile_codec.cpp
  wavelet.cpp
)
add_library(ooc::codec ALIAS ooc_codec)
target_include_directories(ooc_codec PUBLIC ${OOC_INCLUDE_ROOT})
target_link_libraries(ooc_codec PUBLIC ooc::core ooc::partition PRIVATE tsl::robin_map OpenMeshTools OpenMeshCore)
ooc_set_warnings(ooc_codec)
# The base coder's interior positions are double arithmetic that every decoder must repeat bit for bit
# (base_coder.h): no fused multiply-adds, whatever the target.
set_source_files_properties(base_coder.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=off")
# OpenMesh's Property.hh gives g++ 12 a false -Wmaybe-uninitialized (its default-constructed vectors,
# inlined at -O2; ../shared/docs/toolchain.md): off for the one file that includes OpenMesh (g++ only:
# clang, which builds the fuzzers, knows no such warning and refuses the flag).
set_source_files_properties(decimate.cpp PROPERTIES COMPILE_OPTIONS "$<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized>")
