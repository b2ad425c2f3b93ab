include(GoogleTest)

# Where the public test meshes live; tests that need them skip when the folder is missing, unless the
# environment sets OOC_REQUIRE_SHARED_MESHES=1 (CI does), which turns the skip into a failure.
set(OOC_SHARED_DIR "${PROJECT_SOURCE_DIR}/../shared" CACHE PATH "The shared data folder (meshes/, docs/)")

add_library(ooc_test_support STATIC test_support.cpp)
target_include_directories(ooc_test_support PUBLIC ${OOC_INCLUDE_ROOT})
target_link_libraries(ooc_test_support PUBLIC ooc::core GTest::gtest)
target_compile_definitions(ooc_test_support PUBLIC
  OOC_SHARED_DIR="${OOC_SHARED_DIR}"
  OOC_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  OOC_TOOLS_DIR="$<TARGET_FILE_DIR:ooc-synth>"
  $<$<BOOL:${OOC_SANITIZE}>:OOC_SANITIZED=1>)
ooc_set_warnings(ooc_test_support)

# ooc_test(name [USES_OPENCL] sources...). USES_OPENCL: in sanitizer builds LeakSanitizer is off for the
# test process, whose exit-time scan crashes now and then after PoCL's threads ran ("Tracer caught
# signal 11"); ASan and UBSan stay on (tests/test_support.h: opencl_env() does the same for programs).
function(ooc_test name)
  cmake_parse_arguments(T "USES_OPENCL" "" "" ${ARGN})
  add_executable(${name} ${T_UNPARSED_ARGUMENTS})
  target_link_libraries(${name} PRIVATE ooc_test_support GTest::gtest_main)
  ooc_set_warnings(${name})
  set(properties TIMEOUT 600)
  if(OOC_SANITIZE AND T_USES_OPENCL)
    list(APPEND properties ENVIRONMENT "ASAN_OPTIONS=detect_leaks=0:abort_on_error=1")
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES ${properties})
endfunction()

ooc_test(core_tests
  core/io_test.cpp
  core/ply_reader_test.cpp
  core/obj_reader_test.cpp
  core/bad_input_test.cpp
  core/shared_meshes_test.cpp
  core/synth_test.cpp
  core/mesh_stats_test.cpp
  core/memory_test.cpp
  core/fuzz_corpus_test.cpp
  core/tools_test.cpp
  core/surface_distance_test.cpp
  core/vertex_triangles_test.cpp
  core/radix_sort_test.cpp
  core/container_test.cpp
)
add_dependencies(core_tests ooc-synth ooc-info ooc-compare)

ooc_test(partition_tests
  partition/partition_test.cpp
  partition/build_tool_test.cpp
)
target_link_libraries(partition_tests PRIVATE ooc::partition nlohmann_json::nlohmann_json)
add_dependencies(partition_tests ooc-build ooc-extract ooc-remesh ooc-info)

ooc_test(codec_tests
  codec/range_coder_test.cpp
  codec/tile_codec_test.cpp
  codec/detail_refit_test.cpp
  codec/model_coder_test.cpp
  codec/remesh_test.cpp
  codec/wavelet_test.cpp
  codec/base_mesh_test.cpp
  codec/lloyd_test.cpp
  codec/normal_offsets_test.cpp
  codec/surface_fit_test.cpp
  codec/patch_surface_test.cpp
)
target_link_libraries(codec_tests PRIVATE ooc::codec)

ooc_test(kernels_tests USES_OPENCL
  kernels/opencl_test.cpp
  kernels/batch_decoder_test.cpp
)
target_link_libraries(kernels_tests PRIVATE ooc::kernels ooc::codec ooc::renderer)

ooc_test(renderer_tests
  renderer/camera_test.cpp
  renderer/lod_test.cpp
  renderer/render_test.cpp
  renderer/view_tool_test.cpp
  renderer/frame_test.cpp
)
target_link_libraries(renderer_tests PRIVATE ooc::renderer nlohmann_json::nlohmann_json)
add_dependencies(renderer_tests ooc-view ooc-build)

ooc_test(service_tests USES_OPENCL
  tools/serve_test.cpp
  tools/malloc_tunables_test.cpp
)
target_link_libraries(service_tests PRIVATE ooc_service nlohmann_json::nlohmann_json)
add_dependencies(service_tests ooc-serve ooc-build ooc-view)
