cmake_minimum_required(VERSION 3.25)
project(ooc VERSION 0.1.0 LANGUAGES C CXX
        DESCRIPTION "Out-of-core multiresolution coding and paged rendering of huge triangle meshes")
# The container, the spill files and the coders write their integers and floats in memory order:
# little-endian (docs/FORMAT.md).
if(CMAKE_CXX_BYTE_ORDER STREQUAL "BIG_ENDIAN")
  message(FATAL_ERROR "ooc writes little-endian files and needs a little-endian target")
endif()

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

option(OOC_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(OOC_FUZZ "Build the libFuzzer targets (needs clang)" OFF)
option(OOC_WERROR "Treat warnings as errors" ON)
option(OOC_BUILD_TESTS "Build the tests" ON)
option(OOC_BUILD_BENCH "Build the benchmarks" ON)

include(cmake/Warnings.cmake)
include(cmake/Dependencies.cmake)

if(OOC_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# Sources include each other as "ooc/...", "partition/...": the repository root is the include root.
set(OOC_INCLUDE_ROOT ${CMAKE_CURRENT_SOURCE_DIR})

if(OOC_FUZZ)
  # A fuzzing build holds only the libraries and the libFuzzer targets (scripts/fuzz.sh): everything is
  # instrumented for coverage and built with ASan + UBSan.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
  add_subdirectory(ooc)
  add_subdirectory(partition)
  add_subdirectory(codec)
  add_subdirectory(tests/fuzz)
  return()
endif()

add_subdirectory(ooc)
add_subdirectory(partition)
add_subdirectory(codec)
add_subdirectory(kernels)
add_subdirectory(renderer)
add_subdirectory(tools)
if(OOC_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(OOC_BUILD_BENCH)
  add_subdirectory(bench)
endif()
