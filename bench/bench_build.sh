#!/usr/bin/env bash
# Whole-build throughput (issue 5's target: >= 150k input faces/s per core): ooc-build with its
# defaults on all cores, PLY to container, wall time and peak RSS as medians of OOC_BUILD_RUNS runs
# (default 3), input faces/s, and per core (over the cores the machine has). With
# OOC_BASELINE_BUILD=DIR (another build tree, e.g. of an earlier commit), that build's ooc-build runs
# alternated with this one on the same meshes, and the table gives the ratio of the medians (this
# machine is shared and noisy: compare only within one run).
# Usage: bench/bench_build.sh [MESH.ply...]  (default: the 2M-face sphere of `ooc-synth --faces 2M`,
# made here, and igea.ply)
source "$(dirname "$0")/common.sh"
out="$work/build"
mkdir -p "$out"
cmake --build "$build" --target ooc-build ooc-synth > "$out/build.log"
runs="${OOC_BUILD_RUNS:-3}"
baseline="${OOC_BASELINE_BUILD:-}"
if (($#)); then
  inputs=("$@")
else
  [[ -f "$out/synthetic-2M.ply" ]] || "$build/tools/ooc-synth" --faces 2M -o "$out/synthetic-2M.ply" -q
  inputs=("$out/synthetic-2M.ply" "$root/../shared/meshes/igea.ply")
fi
cores=$(nproc)
median() { printf "%s\n" "$@" | sort -g | awk '{a[NR]=$1} END {print (NR%2) ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2}'; }
faces_of() { awk '/^element face/ {print $3; exit}' "$1"; }

printf "| mesh | input faces | build | wall s (median of %s) | input faces/s | per core (%s cores) | peak RSS MiB | container bytes |\n" "$runs" "$cores"
printf "|---|---:|---|---:|---:|---:|---:|---:|\n"
for mesh in "${inputs[@]}"; do
  name=$(basename "$mesh" .ply)
  faces=$(faces_of "$mesh")
  builds=("$build")
  [[ -n "$baseline" ]] && builds+=("$baseline")
  declare -A walls=() peaks=() bytes=()
  for ((run = 1; run <= runs; run++)); do
    for b in "${builds[@]}"; do
      tag=$([[ "$b" == "$build" ]] && echo this || echo baseline)
      timed "build-$name-$tag" "$b/tools/ooc-build" "$mesh" -o "$out/$name-$tag.ooc" -q
      walls[$tag]+="$WALL " peaks[$tag]+="$PEAK_KB "
      bytes[$tag]=$(stat -c %s "$out/$name-$tag.ooc")
    done
  done
  for tag in this baseline; do
    [[ -n "${walls[$tag]:-}" ]] || continue
    # shellcheck disable=SC2086
    wall=$(median ${walls[$tag]}) peak=$(median ${peaks[$tag]})
    rate=$(awk -v f="$faces" -v w="$wall" 'BEGIN {printf "%.0f", f / w}')
    per_core=$(awk -v r="$rate" -v c="$cores" 'BEGIN {printf "%.0f", r / c}')
    label=$([[ $tag == this ]] && echo "$build" || echo "$baseline")
    printf "| %s | %s | %s | %s | %s | %s | %s | %s |\n" "$name" "$faces" "$(basename "$(dirname "$label")")/$(basename "$label")" \
      "$wall" "$rate" "$per_core" "$(mib "$peak")" "${bytes[$tag]}"
  done
  if [[ -n "$baseline" ]]; then
    # shellcheck disable=SC2086
    printf "| %s | | baseline / this time | %s | | | | |\n" "$name" "$(ratio "$(median ${walls[baseline]})" "$(median ${walls[this]})")"
  fi
  unset walls peaks bytes
done
