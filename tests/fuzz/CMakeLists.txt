# libFuzzer targets (clang only): cmake -DOOC_FUZZ=ON -DCMAKE_CXX_COMPILER=clang++-14 ...
# scripts/fuzz.sh builds and runs each for a bounded time against tests/fuzz/corpus.
foreach(name ply obj)
  add_executable(fuzz_${name} ${name}_fuzzer.cpp)
  target_link_libraries(fuzz_${name} PRIVATE ooc::core)
  target_compile_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
endforeach()
add_executable(fuzz_container container_fuzzer.cpp)
target_include_directories(fuzz_container PRIVATE ${OOC_INCLUDE_ROOT})
target_link_libraries(fuzz_container PRIVATE ooc::codec)
target_compile_options(fuzz_container PRIVATE -fsanitize=fuzzer)
target_link_options(fuzz_container PRIVATE -fsanitize=fuzzer)
