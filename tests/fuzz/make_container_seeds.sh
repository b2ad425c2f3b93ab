#!/usr/bin/env bash
# Rebuilds the container fuzzer's seeds (tests/fuzz/corpus/container/*.ooc) with this tree's tools,
# after a change of the container or codec format: small models that cover several patches, tile
# blocks (more than 16 tiles), the lattice quantizer, holes and genus 1.
# Usage: tests/fuzz/make_container_seeds.sh [BUILD_DIR]   (default: build)
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
tools="$root/${1:-build}/tools"
out="$root/tests/fuzz/corpus/container"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
"$tools/ooc-synth" --faces 3000 -o "$work/sphere-3k.ply" -q
"$tools/ooc-synth" --faces 6000 -o "$work/sphere-6k.ply" -q
"$tools/ooc-synth" --faces 2000 --shape terrain --holes 3 -o "$work/terrain-2k.ply" -q
"$tools/ooc-synth" --faces 1000 --shape torus -o "$work/torus-1k.ply" -q
"$tools/ooc-build" "$work/sphere-3k.ply" -o "$out/sphere-3k-4patches.ooc" --levels 3 --patch-faces 800 -q
"$tools/ooc-build" "$work/sphere-3k.ply" -o "$out/sphere-3k-lattice.ooc" --levels 3 --quantizer lattice -q
"$tools/ooc-build" "$work/sphere-6k.ply" -o "$out/sphere-6k-blocks.ooc" --levels 2 --patch-faces 260 -q
"$tools/ooc-build" "$work/terrain-2k.ply" -o "$out/terrain-2k-holes.ooc" --levels 3 -q
"$tools/ooc-build" "$work/torus-1k.ply" -o "$out/torus-1k.ooc" --levels 3 -q
ls -l "$out"
