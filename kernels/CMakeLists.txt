# kernels: OpenCL kernels (kept as .cl sources here, embedded into the binary at build time) and
# their host side.
find_package(OpenCL REQUIRED)
set(OOC_CL_SOURCES selftest.cl decode.cl)
set(embedded ${CMAKE_CURRENT_BINARY_DIR}/embedded_kernels.cpp)
# Passed comma-separated: a ';' would split the command line.
string(REPLACE ";" "," cl_list "${OOC_CL_SOURCES}")
list(TRANSFORM OOC_CL_SOURCES PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/ OUTPUT_VARIABLE cl_paths)
add_custom_command(
  OUTPUT ${embedded}
  COMMAND ${CMAKE_COMMAND} -DOUTPUT=${embedded} -DSOURCES=${cl_list} -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed.cmake
  DEPENDS ${cl_paths} ${CMAKE_CURRENT_SOURCE_DIR}/embed.cmake
  COMMENT "Embedding OpenCL kernels")
add_library(ooc_kernels opencl.cpp batch_decoder.cpp ${embedded})
add_library(ooc::kernels ALIAS ooc_kernels)
target_include_directories(ooc_kernels PUBLIC ${OOC_INCLUDE_ROOT})
target_compile_definitions(ooc_kernels PUBLIC CL_TARGET_OPENCL_VERSION=120)
target_link_libraries(ooc_kernels PUBLIC ooc::core ooc::codec OpenCL::OpenCL)
ooc_set_warnings(ooc_kernels)
