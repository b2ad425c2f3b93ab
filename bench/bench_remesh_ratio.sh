#!/usr/bin/env bash
# Remeshing error against the vertex budget: ooc-remesh --vertex-ratio R (the finest level's vertices over the
# input's) for several R on every public mesh; level 4 against the input (ooc-remesh's own measurement, 1M samples
# per mesh: symmetric RMS and Hausdorff, PSNR = 20 log10(input box diagonal / RMS)). The remesher issue's target is
# RMS PSNR >= 80 dB with at most 4x the input's vertices; the last table gives each mesh's best run within 4x.
# Usage: OOC_BUILD=build bench/bench_remesh_ratio.sh [MESH...]   (names or paths; default: the five public meshes)
# Env: OOC_REMESH_RATIOS (default "2.5 3 3.5 3.8"), OOC_REMESH_SAMPLES (default 1M).
source "$(dirname "$0")/common.sh"
ratios="${OOC_REMESH_RATIOS:-2.5 3 3.5 3.8}"
samples="${OOC_REMESH_SAMPLES:-1M}"
remesh="$build/tools/ooc-remesh"
[[ -x "$remesh" ]] || { echo "bench_remesh_ratio: build $remesh first (OOC_BUILD names the build folder)" >&2; exit 1; }
public_meshes "$@"
rows="$work/remesh_ratio.tsv"
: > "$rows"
for mesh in "${inputs[@]}"; do
  name=$(basename "$mesh" .ply)
  for r in $ratios; do
    log="$work/remesh_ratio_${name}_$r.log"
    "$remesh" "$mesh" -o "$work/remesh_ratio.ply" --vertex-ratio "$r" --error-samples "$samples" > "$log" 2>&1 ||
      { echo "bench_remesh_ratio: ooc-remesh failed on $name at ratio $r (see $log)" >&2; continue; }
    # "level 4: V vertices (X.XXx input), T triangles, P% with min angle >= 30 degrees, PSNR D dB, RMS r, Hausdorff h"
    sed -n 's/^level 4: \([0-9]*\) vertices (\([0-9.]*\)x input), [0-9]* triangles, \([0-9.]*\)% with min angle >= 30 degrees, PSNR \([0-9.inf]*\) dB, RMS \([^,]*\), Hausdorff \(.*\)$/\1\t\2\t\3\t\4\t\5\t\6/p' "$log" |
      awk -v m="$name" -v r="$r" '{print m "\t" r "\t" $0}' >> "$rows"
    echo "bench_remesh_ratio: $name ratio $r done" >&2
  done
done
rm -f "$work/remesh_ratio.ply"
echo "| mesh | --vertex-ratio | level 4 vertices | × input | PSNR dB | RMS | Hausdorff | min angle ≥ 30° |"
echo "|---|---:|---:|---:|---:|---:|---:|---:|"
awk -F'\t' '{printf "| %s | %s | %d | %s | %s | %s | %s | %s%% |\n", $1, $2, $3, $4, $6, $7, $8, $5}' "$rows"
echo
echo "Best PSNR with at most 4x the input's vertices (target >= 80 dB):"
echo
echo "| mesh | best --vertex-ratio | × input | PSNR dB | target met |"
echo "|---|---:|---:|---:|---|"
awk -F'\t' '$4 <= 4.0 && (!($1 in best) || $6 > best[$1]) {best[$1] = $6; r[$1] = $2; x[$1] = $4; if (!($1 in order)) {order[$1] = n++; names[n - 1] = $1}}
  END {for (i = 0; i < n; ++i) {m = names[i]; printf "| %s | %s | %s | %s | %s |\n", m, r[m], x[m], best[m], (best[m] >= 80 ? "yes" : "no")}}' "$rows"
