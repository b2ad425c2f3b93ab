#!/usr/bin/env bash
# How much the remesh depends on rounding: `ooc-remesh MESH -o OUT.ply --no-error` (defaults, 2 threads)
# DRAWS times per public mesh, draw 0 as built and draw k with OOC_REMESH_JITTER=k (every foot point of
# the surface walk moved by a pseudo-random 1e-10 of an edge: codec/patch_surface.h), each measured by
# `ooc-compare MESH OUT.ply --samples 300000` (RMS PSNR). Prints per mesh the mean, minimum, maximum and
# draw 0, and the mean over all runs: judge a remesher change by these, not by one run (on thin parts one
# run is one draw of a spread of several dB).
# Usage: [OOC_BUILD=build] [DRAWS=10] bench/bench_remesh_draws.sh [MESH...]   (names in ../shared/meshes)
source "$(dirname "$0")/common.sh"
draws="${DRAWS:-10}"
meshes="$root/../shared/meshes"
for program in "$build/tools/ooc-remesh" "$build/tools/ooc-compare"; do
  [[ -x "$program" ]] || { echo "bench_remesh_draws: build $program first (OOC_BUILD names the build folder)" >&2; exit 1; }
done
[[ "$draws" =~ ^[1-9][0-9]*$ ]] || { echo "bench_remesh_draws: DRAWS must be a positive integer, not '$draws'" >&2; exit 1; }
names=("$@")
if ((${#names[@]} == 0)); then
  while read -r file; do names+=("${file%.ply}"); done < <(sed -n 's/^| `\([^`]*\.ply\)` |.*/\1/p' "$meshes/README.md" 2> /dev/null)
fi
((${#names[@]})) || { echo "bench_remesh_draws: no meshes (is $meshes/README.md there?)" >&2; exit 1; }

results="$work/remesh_draws.txt"
: > "$results"
for name in "${names[@]}"; do
  input="$meshes/$name.ply"
  [[ -f "$input" ]] || { echo "bench_remesh_draws: $input is missing" >&2; exit 1; }
  for ((draw = 0; draw < draws; ++draw)); do
    out="$work/remesh_draw.ply"
    if ((draw == 0)); then
      env -u OOC_REMESH_JITTER "$build/tools/ooc-remesh" "$input" -o "$out" --no-error -q --threads 2
    else
      OOC_REMESH_JITTER="$draw" "$build/tools/ooc-remesh" "$input" -o "$out" --no-error -q --threads 2
    fi
    psnr=$("$build/tools/ooc-compare" "$input" "$out" --samples 300000 | awk '/^psnr rms:/ {print $3}')
    echo "$name $draw $psnr" >> "$results"
  done
done
echo "| mesh | draws | mean PSNR dB | min | max | draw 0 |"
echo "|---|---:|---:|---:|---:|---:|"
awk '{ n[$1]++; s[$1] += $3; if (!($1 in lo) || $3 < lo[$1]) lo[$1] = $3; if (!($1 in hi) || $3 > hi[$1]) hi[$1] = $3;
       if ($2 == 0) first[$1] = $3; if (!($1 in order)) { order[$1] = ++k; name[k] = $1 } t += $3; c++ }
     END { for (i = 1; i <= k; ++i) { m = name[i]; printf "| %s | %d | %.2f | %.2f | %.2f | %.2f |\n", m, n[m], s[m] / n[m], lo[m], hi[m], first[m] }
           printf "| all | %d | %.2f | | | |\n", c, t / c }' "$results"
