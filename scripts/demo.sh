#!/usr/bin/env bash
# Installs the dependencies, builds, and runs the pipeline on a built-in default: a procedural,
# scan-like 2M-face model. Outputs go to out/ (override with OOC_OUT).
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j "$(nproc)"
out="${OOC_OUT:-out}"
mkdir -p "$out"
model="$out/demo_sphere_2M.ply"
./build/tools/ooc-synth --faces 2M --seed 1 --holes 3 -o "$model"
./build/tools/ooc-info "$model" | tee "$out/demo_info.txt"
# The pipeline as far as it is built: ooc-build (partition, remeshing, wavelet coding, container),
# then ooc-extract decodes the container, at its finest level and at level 2.
./build/tools/ooc-build "$model" -o "$out/demo.ooc" --memory 1G --psnr 70 | tee "$out/demo_build.txt"
./build/tools/ooc-extract "$out/demo.ooc" -o "$out/demo_decoded.ply" | tee "$out/demo_extract.txt"
./build/tools/ooc-extract "$out/demo.ooc" -o "$out/demo_level2.ply" --level 2 | tee -a "$out/demo_extract.txt"
./build/tools/ooc-compare "$model" "$out/demo_decoded.ply" --samples 200000 | tee "$out/demo_compare.txt"
# ooc-view renders the container (only what the view needs) and, beside it, the original PLY.
./build/tools/ooc-view "$out/demo.ooc" -o "$out/demo_view.png" --width 1280 --height 720 --stats "$out/demo_view.json"
./build/tools/ooc-view "$out/demo.ooc" -o "$out/demo_view_tiles.png" --width 1280 --height 720 --color-by tile -q
./build/tools/ooc-view "$model" -o "$out/demo_view_ply.png" --width 1280 --height 720 -q
echo
echo "outputs:"
echo "  model:      $model ($out/demo_info.txt)"
echo "  container:  $out/demo.ooc (summary in $out/demo_build.txt)"
echo "  decoded:    $out/demo_decoded.ply (finest), $out/demo_level2.ply (level 2) ($out/demo_extract.txt)"
echo "  distance:   $out/demo_compare.txt (decoded against the model)"
echo "  images:     $out/demo_view.png (the container), $out/demo_view_tiles.png (its tiles), $out/demo_view_ply.png (the PLY)"
