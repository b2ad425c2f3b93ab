# Every dependency comes from Debian 12's packages (scripts/setup.sh installs them).
# The find lines follow ../shared/docs/toolchain.md, which records what is verified on this machine.
find_package(PkgConfig REQUIRED)
find_package(Threads REQUIRED)
find_package(TBB CONFIG REQUIRED)                                  # TBB::tbb
find_package(OpenMesh CONFIG REQUIRED)                             # OpenMeshCore, OpenMeshTools (no version file: no version)
pkg_check_modules(LZ4 REQUIRED IMPORTED_TARGET liblz4)             # PkgConfig::LZ4
pkg_check_modules(XXHASH REQUIRED IMPORTED_TARGET libxxhash)       # PkgConfig::XXHASH
find_package(CLI11 CONFIG REQUIRED)                                # CLI11::CLI11
find_package(nlohmann_json CONFIG REQUIRED)                        # nlohmann_json::nlohmann_json
find_package(tsl-robin-map CONFIG REQUIRED)                        # tsl::robin_map (open addressing: edge maps)
if(OOC_BUILD_TESTS)
  find_package(GTest REQUIRED)                                     # GTest::gtest_main
endif()
