#!/usr/bin/env bash
# ooc-serve under load on loopback: wrk with 32 connections for 60 s (OOC_SERVE_SECONDS), each request
# a 1920x1080 frame at pixel error 1 from one of 16 orbit cameras around the model; then one connection
# for 20 s for the latency of a frame without queueing. Reports throughput, p50/p99 latency, errors
# (wrk's socket errors, timeouts and non-200 answers) and the service's resident memory sampled every
# second (after a warm-up frame, its largest value, at the end). For scale, the same run times one
# ooc-view process rendering the same model (process start to PNG).
# Usage: bench/bench_serve.sh [MESH.ply...]  (default: igea.ply, the largest public mesh, and a
# 20M-face synthetic sphere). Needs wrk (OOC_BENCH_DEPS=1 scripts/setup.sh).
source "$(dirname "$0")/common.sh"
serve="$work/serve"
mkdir -p "$serve"
cmake --build "$build" --target ooc-build ooc-view ooc-serve ooc-synth > "$serve/build.log"
seconds="${OOC_SERVE_SECONDS:-60}"
if (($#)); then
  inputs=("$@")
else
  [[ -f "$serve/synthetic-20M.ply" ]] || "$build/tools/ooc-synth" --faces 20M -o "$serve/synthetic-20M.ply" -q
  inputs=("$root/../shared/meshes/igea.ply" "$serve/synthetic-20M.ply")
fi
printf "| mesh | input tri | clients | requests | req/s | p50 | p99 | errors | RSS warm / max / end | ooc-view process |\n"
printf "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n"
for mesh in "${inputs[@]}"; do
  name=$(basename "$mesh" .ply)
  [[ -f "$serve/$name.ooc" && "$serve/$name.ooc" -nt "$mesh" && "$serve/$name.ooc" -nt "$build/tools/ooc-build" ]] || "$build/tools/ooc-build" "$mesh" -o "$serve/$name.ooc" -q
  "$build/tools/ooc-view" "$serve/$name.ooc" -o "$serve/$name-warm.png" -q  # warms PoCL's and llvmpipe's caches
  timed "serve-view-$name" "$build/tools/ooc-view" "$serve/$name.ooc" -o "$serve/$name-view.png" -q
  view_wall=$WALL
  log="$serve/$name-serve.log"
  "$build/tools/ooc-serve" --model "$name=$serve/$name.ooc" --port 0 > "$log" 2>&1 &
  pid=$!
  trap 'kill "$pid" 2>/dev/null || true' EXIT  # no service left behind when a step fails
  for _ in $(seq 600); do grep -q 'listening on' "$log" && break; sleep 0.1; done
  port=$(sed -n 's|.*listening on http://127.0.0.1:\([0-9]*\)/.*|\1|p' "$log")
  [[ -n "$port" ]] || { cat "$log" >&2; kill "$pid"; exit 1; }
  # 16 cameras on an orbit at the fit distance, slightly from above.
  curl -sf "http://127.0.0.1:$port/models" | python3 -c "
import json, math, sys
m = json.load(sys.stdin)['models'][0]
lo, hi = m['box']['min'], m['box']['max']
c = [(a + b) / 2 for a, b in zip(lo, hi)]
r = math.dist(lo, hi) / 2 / math.sin(math.radians(45) / 2)
for k in range(16):
    a = 2 * math.pi * k / 16
    eye = (c[0] + r * math.sin(a) * 0.97, c[1] + r * 0.25, c[2] + r * math.cos(a) * 0.97)
    print('/render?model=$name&width=1920&height=1080&pixel_error=1&fov=45&eye=%.6g,%.6g,%.6g&target=%.6g,%.6g,%.6g' % (eye + tuple(c)))
" > "$serve/$name-paths.txt"
  curl -sf -o "$serve/$name-first.png" "http://127.0.0.1:$port$(head -1 "$serve/$name-paths.txt")"
  rss() { awk '/VmRSS/ {print $2}' "/proc/$pid/status"; }
  warm_kb=$(rss)
  for clients in 32 1; do
    duration=$seconds
    ((clients == 1)) && duration=20
    (while kill -0 "$pid" 2>/dev/null; do rss; sleep 1; done) > "$serve/$name-rss-$clients.txt" &
    sampler=$!
    OOC_PATHS="$serve/$name-paths.txt" wrk -t "$((clients < 4 ? clients : 4))" -c "$clients" -d "${duration}s" --timeout 300s -s "$root/bench/serve_load.lua" \
      "http://127.0.0.1:$port" > "$serve/$name-wrk-$clients.txt"
    kill "$sampler"; wait "$sampler" 2>/dev/null || true
    line=$(grep '^RESULT' "$serve/$name-wrk-$clients.txt")
    eval "${line#RESULT }"
    max_kb=$(sort -n "$serve/$name-rss-$clients.txt" | tail -1)
    end_kb=$(tail -1 "$serve/$name-rss-$clients.txt")
    errors=$((connect + read + write + timeout + status))
    input_tri=$(LC_ALL=C sed -n '/^end_header/q; p' "$mesh" | awk '$1 == "element" && $2 == "face" {print $3}')
    printf "| %s | %s | %s | %s | %s | %s ms | %s ms | %s | %s / %s / %s MiB | %s s |\n" "$name" "$input_tri" "$clients" "$requests" \
      "$(awk -v n="$requests" -v s="$duration_s" 'BEGIN {printf "%.2f", n / s}')" "$p50_ms" "$p99_ms" "$errors" \
      "$(mib "$warm_kb")" "$(mib "$max_kb")" "$(mib "$end_kb")" "$view_wall"
  done
  kill -TERM "$pid"; wait "$pid"
done
