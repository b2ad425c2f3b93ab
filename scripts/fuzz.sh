#!/usr/bin/env bash
# Builds the libFuzzer targets with clang and runs each for SECONDS (default 30) on a copy of its corpus
# in tests/fuzz/corpus. A crash, a leak, a timeout or an out-of-memory fails the script and leaves the
# reproducer in build-fuzz/findings/.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-30}"
cmake -S . -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DOOC_FUZZ=ON \
  -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 -DOOC_BUILD_TESTS=OFF -DOOC_BUILD_BENCH=OFF >/dev/null
cmake --build build-fuzz -j "$(nproc)"
mkdir -p build-fuzz/findings
for target in ply obj container; do
  work="build-fuzz/corpus-$target"
  rm -rf "$work" && mkdir -p "$work"
  cp "tests/fuzz/corpus/$target/"* "$work/"
  echo "fuzz_$target: ${seconds}s"
  ASAN_OPTIONS=detect_leaks=1 "build-fuzz/tests/fuzz/fuzz_$target" "$work" \
    -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -max_len=65536 \
    -artifact_prefix="build-fuzz/findings/$target-" -print_final_stats=1 2>&1 | tail -n 12
done
