#!/usr/bin/env bash
# Decode throughput in output triangles per second, side by side on the same meshes: ooc's batch
# decoder on PoCL's OpenCL device and in C++ (ooc-extract --device opencl|cpu, the whole model at its
# finest level), draco_decoder on the same mesh encoded by draco_encoder -cl 10 -qp 14, and
# meshoptimizer's index and vertex decoders (ooc-bench-meshopt, 16-bit positions).
# ooc's "decode" is the kernels' part (entropy decoding, dequantization, inverse lifting, seams,
# normals); "whole" adds the part of building the batch plans (parsing, base meshes, subdivision
# topology and stencils on the host) that the decoding does not hide (ooc-extract plans the next batch
# while one decodes), so that it is the whole decode's time. draco_decoder's "decode" is the time it reports itself ("N ms to decode": the
# decoding of the file's bytes, in memory); its wall adds reading the file, writing a PLY and the process
# (ooc-extract's wall, also writing a PLY, with normals, and printing the output's statistics, is beside
# it). The ratios divide ooc's whole decode by draco's own decode time, both in output triangles per
# second. Best of 3 rounds, each round one run of each decoder.
# Also the bytes of each file.
# Usage: bench/bench_decode.sh [MESH...]  (default: the public meshes and a 2M-face synthetic sphere)
source "$(dirname "$0")/common.sh"
meshes="$root/../shared/meshes"
dec="$work/decode"
mkdir -p "$dec"
need=()
command -v draco_encoder > /dev/null || need+=(draco)
[[ -f /usr/include/meshoptimizer.h ]] || need+=(libmeshoptimizer-dev)
install_missing bench_decode "$dec/apt.log" ${need[@]+"${need[@]}"}
[[ -x "$build/bench/ooc-bench-meshopt" ]] || cmake -S "$root" -B "$build" > /dev/null
cmake --build "$build" --target ooc-build ooc-extract ooc-synth ooc-bench-meshopt > "$dec/build.log"

if (($#)); then
  inputs=("$@")
else
  "$build/tools/ooc-synth" --faces 2M -o "$dec/synthetic-2M.ply" -q
  inputs=("$meshes/bunny.ply" "$meshes/armadillo_86k.ply" "$meshes/horse.ply" "$meshes/igea.ply" "$meshes/laurana_50k.ply" "$dec/synthetic-2M.ply")
fi
best() { sort -g | head -1; }
rate() { awk -v t="$1" -v s="$2" 'BEGIN {printf "%.1f", t / s / 1e6}'; }
# times_draco OUT_TRI SECONDS INPUT_TRI DRACO_SECONDS: ooc's output triangles/s over draco's.
times_draco() { awk -v t="$1" -v s="$2" -v i="$3" -v d="$4" 'BEGIN {printf "%.1f x", (t / s) / (i / d)}'; }

printf "| mesh | input tri | ooc bytes | ooc out tri | ooc C++ decode | ooc C++ whole | ooc OpenCL decode | ooc OpenCL whole | ooc-extract wall (OpenCL) | draco bytes | draco_decoder decode | draco_decoder wall | meshopt bytes | meshopt decode | ooc C++ whole / draco decode | ooc OpenCL whole / draco decode |\n"
printf "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n"
for mesh in "${inputs[@]}"; do
  name=$(basename "$mesh" .ply)
  ooc="$dec/$name.ooc"
  "$build/tools/ooc-build" "$mesh" -o "$ooc" -q
  input_tri=$(LC_ALL=C sed -n '/^end_header/q; p' "$mesh" | awk '$1 == "element" && $2 == "face" {print $3}')
  draco_encoder -i "$mesh" -o "$dec/$name.drc" -cl 10 -qp 14 > /dev/null
  declare -A stage=()
  declare -A decode=() whole=() wall=()
  for device in cpu opencl; do
    "$build/tools/ooc-extract" "$ooc" -o "$dec/$name-$device.ply" --device "$device" > /dev/null  # warm (kernel cache)
  done
  # Rounds of one run each (C++, OpenCL, draco_decoder), so that a slow spell of this shared machine
  # falls on all three alike.
  dwall=() ddecode=()
  for run in 1 2 3; do
    for device in cpu opencl; do
      timed "extract-$name-$device" "$build/tools/ooc-extract" "$ooc" -o "$dec/$name-$device.ply" --device "$device"
      line=$(grep "^time: device" "$work/out-extract-$name-$device.log")
      plan=$(sed -E 's/.*plan \(parse, base, topology\) ([0-9.]+) s.*/\1/' <<< "$line")
      d=$(sed -E 's/.*, decode ([0-9.]+) s .*/\1/' <<< "$line")
      decode[$device]+="$d "; whole[$device]+="$(awk -v a="$plan" -v b="$d" 'BEGIN {print a + b}') "; wall[$device]+="$WALL "
    done
    timed "draco-$name" draco_decoder -i "$dec/$name.drc" -o "$dec/$name-draco.ply"
    dwall+=("$WALL")
    ms=$(sed -nE 's/.*\(([0-9]+) ms to decode\).*/\1/p' "$work/out-draco-$name.log")
    [[ -n "$ms" ]] || { echo "bench_decode: draco_decoder did not report its decode time" >&2; exit 1; }
    ddecode+=("$(awk -v ms="$ms" 'BEGIN {print ms / 1000}')")
  done
  for device in cpu opencl; do
    stage[$device-decode]=$(printf "%s\n" ${decode[$device]} | best)
    stage[$device-whole]=$(printf "%s\n" ${whole[$device]} | best)
    stage[$device-wall]=$(printf "%s\n" ${wall[$device]} | best)
  done
  out_tri=$(grep "^output:" "$work/out-extract-$name-cpu.log" | sed -E 's/.* vertices, ([0-9]+) triangles;.*/\1/')
  cmp -s "$dec/$name-cpu.ply" "$dec/$name-opencl.ply" || echo "bench_decode: $name: the OpenCL and C++ outputs differ" >&2
  draco_wall=$(printf "%s\n" "${dwall[@]}" | best)
  draco_decode=$(printf "%s\n" "${ddecode[@]}" | best)
  # draco_decoder reports whole milliseconds: a 0 ms decode counts as 0.5 ms.
  draco_decode=$(awk -v d="$draco_decode" 'BEGIN {print (d > 0 ? d : 0.0005)}')
  draco_rate=$(rate "$input_tri" "$draco_decode")
  mo=$("$build/bench/ooc-bench-meshopt" "$mesh")
  mo_bytes=$(sed -E 's/.*index ([0-9]+) bytes, vertex \(16-bit xyz\) ([0-9]+) bytes.*/\1 \2/' <<< "$mo" | awk '{print $1 + $2}')
  mo_rate=$(sed -E 's/.* = ([0-9.]+) M triangles\/s.*/\1/' <<< "$mo")
  printf "| %s | %s | %s | %s | %s M/s | %s M/s | %s M/s | %s M/s | %s s | %s | %s s (%s M/s) | %s s | %s | %s M/s | %s | %s |\n" \
    "$name" "$input_tri" "$(stat -c %s "$ooc")" "$out_tri" \
    "$(rate "$out_tri" "${stage[cpu-decode]}")" "$(rate "$out_tri" "${stage[cpu-whole]}")" \
    "$(rate "$out_tri" "${stage[opencl-decode]}")" "$(rate "$out_tri" "${stage[opencl-whole]}")" "${stage[opencl-wall]}" \
    "$(stat -c %s "$dec/$name.drc")" "$draco_decode" "$draco_rate" "$draco_wall" "$mo_bytes" "$mo_rate" \
    "$(times_draco "$out_tri" "${stage[cpu-whole]}" "$input_tri" "$draco_decode")" \
    "$(times_draco "$out_tri" "${stage[opencl-whole]}" "$input_tri" "$draco_decode")"
done
