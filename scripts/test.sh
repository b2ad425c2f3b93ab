#!/usr/bin/env bash
# Installs the dependencies, builds, and runs the whole test suite:
#   1. the release build's tests (CTest),
#   2. the same tests built with AddressSanitizer + UndefinedBehaviorSanitizer,
#   3. every libFuzzer target for a bounded time (OOC_FUZZ_SECONDS, default 30 s each).
# Tests that need ../shared/meshes skip when it is missing, or fail with OOC_REQUIRE_SHARED_MESHES=1.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
jobs=$(nproc)

echo "== release build and tests"
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j "$jobs"
ctest --test-dir build --output-on-failure -j "$jobs"

echo "== sanitizer build (ASan + UBSan) and tests"
cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DOOC_SANITIZE=ON -DOOC_BUILD_BENCH=OFF >/dev/null
cmake --build build-asan -j "$jobs"
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  LSAN_OPTIONS="suppressions=$PWD/scripts/lsan.supp:print_suppressions=0" \
  ctest --test-dir build-asan --output-on-failure -j "$jobs"

echo "== fuzzing"
./scripts/fuzz.sh "${OOC_FUZZ_SECONDS:-30}"
echo "== all tests passed"
