# Generates a C++ file holding the given OpenCL sources as raw string literals (run at build time).
# -DOUTPUT=... -DSOURCES=a.cl,b.cl -DSOURCE_DIR=...
string(REPLACE "," ";" SOURCES "${SOURCES}")
set(body "// Generated from kernels/*.cl by kernels/embed.cmake. Do not edit.\n#include <string_view>\n\nnamespace ooc::kernels::embedded {\nstruct File { std::string_view name, text; };\nextern const File kFiles[];\nextern const int kFileCount;\nconst File kFiles[] = {\n")
foreach(src ${SOURCES})
  file(READ "${SOURCE_DIR}/${src}" text)
  string(APPEND body "  {\"${src}\", R\"ooc_cl(${text})ooc_cl\"},\n")
endforeach()
list(LENGTH SOURCES count)
string(APPEND body "};\nconst int kFileCount = ${count};\n}  // namespace ooc::kernels::embedded\n")
file(WRITE "${OUTPUT}.tmp" "${body}")
file(RENAME "${OUTPUT}.tmp" "${OUTPUT}")
