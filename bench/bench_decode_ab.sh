#!/usr/bin/env bash
# A small decode timed side by side: two ooc-extract binaries (or one binary under two environments)
# run alternately on the same container, N runs each, and the median and best of their whole decode
# (the plan time the decode did not hide plus the decode, as bench/bench_decode.sh counts it). For
# changes worth a millisecond or two on the public meshes, where one run of each says nothing on this
# shared machine.
# Usage: bench/bench_decode_ab.sh FILE.ooc [--device cpu|opencl] [--runs N] [--a BINARY] [--b BINARY]
#        [--env-a VAR=VALUE] [--env-b VAR=VALUE]
# (the binaries default to this build's libexec/ooc-extract; the environments to none)
source "$(dirname "$0")/common.sh"
container="" device=cpu runs=15 env_a="" env_b=""
a="$build/tools/libexec/ooc-extract" b="$build/tools/libexec/ooc-extract"
while (($#)); do
  case "$1" in
    --device) device="$2"; shift 2 ;;
    --runs) runs="$2"; shift 2 ;;
    --a) a="$2"; shift 2 ;;
    --b) b="$2"; shift 2 ;;
    --env-a) env_a="$2"; shift 2 ;;
    --env-b) env_b="$2"; shift 2 ;;
    -*) echo "bench_decode_ab: unknown option $1" >&2; exit 2 ;;
    *) container="$1"; shift ;;
  esac
done
[[ -f "$container" ]] || { echo "bench_decode_ab: no container given (or not found): '$container'" >&2; exit 2; }
[[ "$runs" =~ ^[1-9][0-9]*$ ]] || { echo "bench_decode_ab: --runs must be a positive whole number" >&2; exit 2; }
# The malloc tunables the launcher gives the installed programs (the libexec binaries are run directly).
export GLIBC_TUNABLES=glibc.malloc.hugetlb=1:glibc.malloc.mmap_threshold=1073741824:glibc.malloc.trim_threshold=1073741824:glibc.malloc.top_pad=67108864:glibc.malloc.arena_max=1
one() {  # one BINARY ENV: prints the whole decode in seconds
  local line
  line=$(env ${2:+"$2"} "$1" "$container" -o "$work/ab.ply" --device "$device" | grep "^time: device")
  sed -E 's/.*plan \(parse, base, topology\) ([0-9.]+) s not hidden.*, decode ([0-9.]+) s .*/\1 \2/' <<< "$line" | awk '{printf "%.4f\n", $1 + $2}'
}
one "$a" "$env_a" > /dev/null  # warm the file and the kernel caches
one "$b" "$env_b" > /dev/null
results=()
for ((i = 0; i < runs; ++i)); do
  results+=("A $(one "$a" "$env_a")" "B $(one "$b" "$env_b")")
done
printf "%s\n" "${results[@]}" | awk '
  { v[$1] = v[$1] " " $2 }
  END {
    for (k in v) {
      n = split(v[k], x, " ")
      for (i = 1; i <= n; ++i) for (j = i + 1; j <= n; ++j) if (x[j] < x[i]) { t = x[i]; x[i] = x[j]; x[j] = t }
      median = n % 2 ? x[(n + 1) / 2] : (x[n / 2] + x[n / 2 + 1]) / 2
      printf "%s: median %.4f s, best %.4f s (%d runs)\n", k, median, x[1], n
    }
  }' | sort
