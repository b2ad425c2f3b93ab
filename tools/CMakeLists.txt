# Command-line programs. Tools depend on the libraries, never the other way round.
add_library(ooc_tool_support STATIC tool_support.cpp)
target_include_directories(ooc_tool_support PUBLIC ${OOC_INCLUDE_ROOT})
target_link_libraries(ooc_tool_support PUBLIC ooc::core CLI11::CLI11 nlohmann_json::nlohmann_json)
ooc_set_warnings(ooc_tool_support)

function(ooc_tool name source)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE ooc_tool_support ${ARGN})
  ooc_set_warnings(${name})
endfunction()

# The viewing programs and the builders start through a small front (launcher.cpp) that sets glibc's
# malloc tunables and runs the program itself from libexec/ under the same name.
function(ooc_fronted_tool name source)
  ooc_tool(${name}-program ${source} ${ARGN})
  set_target_properties(${name}-program PROPERTIES OUTPUT_NAME ${name} RUNTIME_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/libexec)
  add_executable(${name} launcher.cpp)
  target_include_directories(${name} PRIVATE ${OOC_INCLUDE_ROOT})
  ooc_set_warnings(${name})
  add_dependencies(${name} ${name}-program)
endfunction()

ooc_tool(ooc-synth ooc_synth.cpp)
ooc_tool(ooc-info ooc_info.cpp)
ooc_fronted_tool(ooc-build ooc_build.cpp ooc::partition ooc::codec)
ooc_fronted_tool(ooc-remesh ooc_remesh.cpp ooc::codec)
ooc_tool(ooc-compare ooc_compare.cpp)
ooc_fronted_tool(ooc-extract ooc_extract.cpp ooc::codec ooc::kernels)
ooc_fronted_tool(ooc-view ooc_view.cpp ooc::codec ooc::kernels ooc::renderer)

# The render service: a library (tests link it) and the ooc-serve program.
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)  # Debian's httplib is a compiled library
add_library(ooc_service STATIC render_service.cpp)
target_link_libraries(ooc_service PUBLIC ooc_tool_support ooc::renderer ooc::kernels PkgConfig::HTTPLIB)
ooc_set_warnings(ooc_service)
ooc_fronted_tool(ooc-serve ooc_serve.cpp ooc_service)
