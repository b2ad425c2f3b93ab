#!/usr/bin/env bash
# ooc-view on a container against ooc-view on the original PLY, same renderer, 1920x1080, pixel error 1:
# time to first frame (process start to PNG written, the process's wall time; median of 5 runs
# alternated with the PLY path's), peak resident memory (median),
# and the steady frames of an 8-frame orbit around the container (the page cache already warm).
# The floor: the same program drawing a one-triangle PLY at the same size (process start, llvmpipe's
# LLVM, the OSMesa context and framebuffer, the PNG), which no container can go below; the last two
# columns are the PLY path's time and peak RSS over the floor's, the most any container path could gain.
# Usage: bench/bench_view.sh [MESH.ply...]  (default: igea.ply, the largest public mesh, and a 2M-face
# synthetic sphere). The container is built with ooc-build's defaults (and reused while newer than
# both the mesh and ooc-build).
source "$(dirname "$0")/common.sh"
view="$work/view"
mkdir -p "$view"
cmake --build "$build" --target ooc-build ooc-view ooc-synth > "$view/build.log"
if (($#)); then
  inputs=("$@")
else
  "$build/tools/ooc-synth" --faces 2M -o "$view/synthetic-2M.ply" -q
  inputs=("$root/../shared/meshes/igea.ply" "$view/synthetic-2M.ply")
fi
median() { printf "%s\n" "$@" | sort -g | sed -n 3p; }
python3 -c "
import struct, sys
with open(sys.argv[1], 'wb') as f:
    f.write(b'ply\\nformat binary_little_endian 1.0\\nelement vertex 3\\nproperty float x\\nproperty float y\\nproperty float z\\n'
            b'element face 1\\nproperty list uchar int vertex_indices\\nend_header\\n')
    f.write(struct.pack('<9f', 0, 0, 0, 1, 0, 0, 0, 1, 0) + struct.pack('<B3i', 3, 0, 1, 2))" "$view/one-triangle.ply"
"$build/tools/ooc-view" "$view/one-triangle.ply" -o "$view/one-triangle.png" -q  # warms llvmpipe's cache
floor_walls=() floor_peaks=()
for run in 1 2 3 4 5; do
  timed "view-one-triangle" "$build/tools/ooc-view" "$view/one-triangle.ply" -o "$view/one-triangle.png" -q
  floor_walls+=("$WALL") floor_peaks+=("$PEAK_KB")
done
floor_wall=$(median "${floor_walls[@]}") floor_peak=$(median "${floor_peaks[@]}")
echo "floor (one-triangle PLY, 1920x1080, median of 5): $floor_wall s, $(mib "$floor_peak") MiB"
echo
printf "| mesh | input tri | container first frame (median of 5) | its peak RSS | tiles drawn / total | triangles drawn | bytes read | PLY first frame (median of 5) | its peak RSS | PLY / container time | orbit frame (median of 7) | PLY / floor time | PLY / floor RSS |\n"
printf "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n"
for mesh in "${inputs[@]}"; do
  name=$(basename "$mesh" .ply)
  [[ -f "$view/$name.ooc" && "$view/$name.ooc" -nt "$mesh" && "$view/$name.ooc" -nt "$build/tools/ooc-build" ]] || "$build/tools/ooc-build" "$mesh" -o "$view/$name.ooc" -q
  "$build/tools/ooc-view" "$view/$name.ooc" -o "$view/$name-warm.png" -q  # warms PoCL's and llvmpipe's caches
  # Five runs of each path, alternated (this machine is shared and noisy): the medians of the wall
  # times and of the peak RSS.
  ooc_walls=() ooc_peaks=() ply_walls=() ply_peaks=()
  for run in 1 2 3 4 5; do
    timed "view-$name-ooc" "$build/tools/ooc-view" "$view/$name.ooc" -o "$view/$name-ooc.png" --stats "$view/$name-ooc.json" -q
    ooc_walls+=("$WALL") ooc_peaks+=("$PEAK_KB")
    timed "view-$name-ply" "$build/tools/ooc-view" "$mesh" -o "$view/$name-ply.png" -q
    ply_walls+=("$WALL") ply_peaks+=("$PEAK_KB")
  done
  ooc_wall=$(median "${ooc_walls[@]}") ooc_peak=$(median "${ooc_peaks[@]}")
  ply_wall=$(median "${ply_walls[@]}") ply_peak=$(median "${ply_peaks[@]}")
  "$build/tools/ooc-view" "$view/$name.ooc" --orbit 8 --out-dir "$view/$name-orbit" --stats "$view/$name-orbit.json" -q
  stats=$(python3 -c "
import json
s = json.load(open('$view/$name-ooc.json'))[0]
o = json.load(open('$view/$name-orbit.json'))
frames = sorted(f['frame_s'] for f in o[1:])
print(s['tiles_drawn'], s['tiles_total'], s['triangles_drawn'], s['bytes_read'], '%.3f' % frames[len(frames) // 2])")
  read -r drawn total tri bytes orbit_s <<< "$stats"
  input_tri=$(LC_ALL=C sed -n '/^end_header/q; p' "$mesh" | awk '$1 == "element" && $2 == "face" {print $3}')
  printf "| %s | %s | %s s | %s MiB | %s / %s | %s | %s | %s s | %s MiB | %s | %s s | %s | %s |\n" "$name" "$input_tri" "$ooc_wall" "$(mib "$ooc_peak")" \
    "$drawn" "$total" "$tri" "$bytes" "$ply_wall" "$(mib "$ply_peak")" "$(ratio "$ply_wall" "$ooc_wall")" "$orbit_s" \
    "$(ratio "$ply_wall" "$floor_wall")" "$(ratio "$ply_peak" "$floor_peak")"
done
