#!/usr/bin/env bash
# Rate against distortion: ooc (ooc-build --quality sweep) beside Draco (draco_encoder -cl 10 -qp sweep) on the
# public meshes. Rate is bits per input vertex (file bytes x 8 / vertices in the input PLY header); distortion is
# ooc-compare's "psnr rms" (20 log10(bbox diagonal / symmetric RMS surface distance)) of the decoded mesh against
# the input, the same measure for both codecs. Each codec's curve is its rate-distortion Pareto front
# (points beaten by a cheaper point are dropped and listed), interpolated linearly in log rate; no extrapolation.
# Also: the remeshing ceiling (ooc-remesh output against the input, which bounds ooc's PSNR at high rate), and
# ooc-build / draco_encoder wall times at one setting each.
# Usage: OOC_BUILD=build-rd bench/bench_rd.sh [MESH...]   (names or paths; default: all of ../shared/meshes)
# Env: OOC_RD_BUILD_ARGS (more ooc-build options, e.g. "--vertex-ratio 3.5"; with OOC_RD_TAG, a suffix for the
#      result files and the plot, so that such a run keeps the default run's), OOC_RD_REMESH_ARGS (the
#      ceiling's ooc-remesh options; default OOC_RD_BUILD_ARGS, set it empty for coding-only options such as
#      "--quantizer lattice"), OOC_RD_QUALITIES (ooc --quality values), OOC_RD_QP (Draco -qp values), OOC_RD_TIME_QUALITY, OOC_RD_TIME_QP
#      (the settings timed), OOC_RD_SAMPLES (ooc-compare --samples), OOC_RD_REPORT_ONLY=1 (print the tables again
#      from the last run's CSVs). Results: bench/results/rd.csv (interpolated), bench/results/rd_points.csv (every
#      measured point); tables on stdout; the plot docs/rd.png (every mesh: both codecs' points and Pareto fronts,
#      the remeshing ceiling, the 60-75 dB band of the target; matplotlib, Debian's python3-matplotlib).
source "$(dirname "$0")/common.sh"
results="$root/bench/results"
rd="$work/rd"
mkdir -p "$rd" "$results"
# Every 3 qualities where the 60-75 dB band lies on these meshes (a step of 6 spans about 3 dB there, which
# interpolating in log rate over-estimates by up to 10% where the curve bends), every 6 around it.
qualities="${OOC_RD_QUALITIES:-36 42 48 54 57 60 63 66 69 72 75 78 81 84 87 90 93 96 99 102 105 108 111 114 117 120 123 126 132 144}"
qps="${OOC_RD_QP:-5 6 7 8 9 10 11 12 13 14 15 16}"
time_quality="${OOC_RD_TIME_QUALITY:-84}"
time_qp="${OOC_RD_TIME_QP:-11}"
samples="${OOC_RD_SAMPLES:-1000000}"
build_args=(${OOC_RD_BUILD_ARGS:-})
# The ceiling's ooc-remesh takes the remeshing options only (default: the same as ooc-build's).
remesh_args=(${OOC_RD_REMESH_ARGS-${OOC_RD_BUILD_ARGS:-}})
tag="${OOC_RD_TAG:+_$OOC_RD_TAG}"

need=()
command -v draco_encoder > /dev/null || need+=(draco)
[[ -x /usr/bin/time ]] || need+=(time)
# Debian's python3 (a pyenv or venv python3 earlier on PATH does not see Debian's modules).
plot_python=/usr/bin/python3
[[ -x "$plot_python" ]] || plot_python=python3
"$plot_python" -c "import matplotlib" 2> /dev/null || need+=(python3-matplotlib)
install_missing bench_rd "$rd/apt.log" ${need[@]+"${need[@]}"}
for program in ooc-build ooc-extract ooc-compare; do
  [[ -x "$build/tools/$program" ]] || { echo "bench_rd: build $build/tools/$program first (OOC_BUILD names the build folder)" >&2; exit 1; }
done
remesh="$build/tools/ooc-remesh"
[[ -x "$remesh" ]] || { echo "bench_rd: no $remesh: the remeshing ceiling is skipped" >&2; remesh=""; }

public_meshes "$@"

# header_count FILE ELEMENT: the count of one element in a PLY header.
header_count() { LC_ALL=C sed -n '/^end_header/q; p' "$1" | awk -v e="$2" '$1 == "element" && $2 == e {print $3; exit}'; }
# psnr A B: ooc-compare's "psnr rms" in dB.
psnr() { "$build/tools/ooc-compare" "$1" "$2" --samples "$samples" | awk '/^psnr rms:/ {print $3}'; }
bpv() { awk -v b="$1" -v v="$2" 'BEGIN {printf "%.4f", b * 8 / v}'; }

points="$results/rd_points$tag.csv"
timing="$rd/timing$tag.csv"
ceiling="$rd/ceiling$tag.csv"
if [[ "${OOC_RD_REPORT_ONLY:-0}" != 1 ]]; then
  echo "mesh,codec,setting,bytes,bpv,psnr_db" > "$points"
  echo "mesh,vertices,faces,ooc_quality,ooc_wall_s,ooc_1t_wall_s,draco_qp,draco_wall_s" > "$timing"
  echo "mesh,remesh_psnr_db,remesh_vertices" > "$ceiling"
fi
# OOC_RD_REPORT_ONLY=1: only print the tables again from the CSVs of the last run.
[[ "${OOC_RD_REPORT_ONLY:-0}" == 1 ]] && inputs=()
for mesh in "${inputs[@]}"; do
  name=$(basename "$mesh" .ply)
  vertices=$(header_count "$mesh" vertex)
  faces=$(header_count "$mesh" face)
  # Draco codes every attribute the PLY has: make sure only positions are in the input.
  extra=$(LC_ALL=C sed -n '/^element face/q; /^property/p' "$mesh" | awk '$NF != "x" && $NF != "y" && $NF != "z"' | wc -l)
  ((extra == 0)) || { echo "bench_rd: $mesh has vertex properties besides x y z: strip them first" >&2; exit 1; }
  echo "bench_rd: $name ($vertices vertices, $faces faces)" >&2

  for q in $qualities; do
    out="$rd/${name}_q$q"
    if ! "$build/tools/ooc-build" "$mesh" -o "$out.ooc" --quality "$q" ${build_args[@]+"${build_args[@]}"} > "$out.build.log" 2>&1; then
      echo "bench_rd: ooc-build failed on $name at quality $q (see $out.build.log)" >&2
      echo "$name,ooc,$q,,,failed" >> "$points"; continue
    fi
    "$build/tools/ooc-extract" "$out.ooc" -o "$out.ply" > "$out.extract.log" 2>&1 ||
      { echo "bench_rd: ooc-extract failed on $name at quality $q" >&2; echo "$name,ooc,$q,,,failed" >> "$points"; continue; }
    bytes=$(stat -c %s "$out.ooc")
    echo "$name,ooc,$q,$bytes,$(bpv "$bytes" "$vertices"),$(psnr "$mesh" "$out.ply")" >> "$points"
    rm -f "$out.ply"
  done
  for qp in $qps; do
    out="$rd/${name}_qp$qp"
    draco_encoder -i "$mesh" -o "$out.drc" -cl 10 -qp "$qp" > "$out.enc.log" 2>&1
    draco_decoder -i "$out.drc" -o "$out.ply" > "$out.dec.log" 2>&1
    # The decoded file must carry positions only, and every input vertex and face.
    [[ "$(header_count "$out.ply" vertex) $(header_count "$out.ply" face)" == "$vertices $faces" ]] ||
      echo "bench_rd: Draco changed the element counts of $name at qp $qp" >&2
    bytes=$(stat -c %s "$out.drc")
    echo "$name,draco,$qp,$bytes,$(bpv "$bytes" "$vertices"),$(psnr "$mesh" "$out.ply")" >> "$points"
    rm -f "$out.ply"
  done

  if [[ -n "$remesh" ]]; then
    "$remesh" "$mesh" -o "$rd/${name}_remesh.ply" --no-error ${remesh_args[@]+"${remesh_args[@]}"} > "$rd/${name}_remesh.log" 2>&1 ||
      { echo "bench_rd: ooc-remesh failed on $name: $(tail -2 "$rd/${name}_remesh.log")" >&2; exit 1; }
    echo "$name,$(psnr "$mesh" "$rd/${name}_remesh.ply"),$(header_count "$rd/${name}_remesh.ply" vertex)" >> "$ceiling"
    rm -f "$rd/${name}_remesh.ply"
  fi

  # Timing, side by side: ooc-build (all cores, then 1 thread) and draco_encoder (1 thread), input in cache.
  timed rd-ooc-$name "$build/tools/ooc-build" "$mesh" -o "$rd/t.ooc" --quality "$time_quality" ${build_args[@]+"${build_args[@]}"}
  ooc_wall=$WALL
  timed rd-ooc1-$name "$build/tools/ooc-build" "$mesh" -o "$rd/t.ooc" --quality "$time_quality" --threads 1 ${build_args[@]+"${build_args[@]}"}
  ooc1_wall=$WALL
  timed rd-draco-$name draco_encoder -i "$mesh" -o "$rd/t.drc" -cl 10 -qp "$time_qp"
  echo "$name,$vertices,$faces,$time_quality,$ooc_wall,$ooc1_wall,$time_qp,$WALL" >> "$timing"
  rm -f "$rd/t.ooc" "$rd/t.drc"
done

python3 - "$points" "$timing" "$ceiling" "$results/rd$tag.csv" "$(nproc)" <<'EOF'
import csv, math, sys
points_csv, timing_csv, ceiling_csv, out_csv, cores = sys.argv[1:]
RATES = [1, 2, 4, 6, 8]
PSNRS = [60, 65, 70, 75]

def read(path):
    with open(path) as f:
        return list(csv.DictReader(f))

curves, failed = {}, []
for r in read(points_csv):
    if r["psnr_db"] in ("", "failed"):
        failed.append(f"{r['mesh']} {r['codec']} {r['setting']}")
        continue
    curves.setdefault((r["mesh"], r["codec"]), []).append((float(r["bpv"]), float(r["psnr_db"]), r["setting"]))
meshes = list(dict.fromkeys(m for m, _ in curves))

dropped = []
def front(mesh, codec):
    """Pareto front sorted by rate: each kept point has a higher PSNR than every cheaper one."""
    pts = sorted(curves.get((mesh, codec), []))
    kept, best = [], -math.inf
    for p in pts:
        if p[1] > best:
            kept.append(p); best = p[1]
        else:
            dropped.append(f"{mesh} {codec} {p[2]}: {p[0]:.3f} bpv, {p[1]:.2f} dB")
    return kept

def psnr_at(pts, rate):
    for (r0, p0, _), (r1, p1, _) in zip(pts, pts[1:]):
        if r0 <= rate <= r1:
            t = (math.log(rate) - math.log(r0)) / (math.log(r1) - math.log(r0))
            return p0 + t * (p1 - p0)
    return None

def rate_at(pts, psnr):
    for (r0, p0, _), (r1, p1, _) in zip(pts, pts[1:]):
        if p0 <= psnr <= p1:
            t = (psnr - p0) / (p1 - p0)
            return math.exp(math.log(r0) + t * (math.log(r1) - math.log(r0)))
    return None

fmt = lambda v, f: "—" if v is None else f.format(v)
fronts = {(m, c): front(m, c) for m in meshes for c in ("ooc", "draco")}
rows = []
print("PSNR (dB) at a fixed rate (bits per input vertex), ooc / Draco:\n")
print("| mesh | " + " | ".join(f"{r} bpv" for r in RATES) + " |")
print("|---|" + "---:|" * len(RATES))
for m in meshes:
    cells = []
    for r in RATES:
        a, b = psnr_at(fronts[m, "ooc"], r), psnr_at(fronts[m, "draco"], r)
        cells.append(f"{fmt(a, '{:.1f}')} / {fmt(b, '{:.1f}')}")
        rows.append([m, "psnr_at_rate", r, fmt(a, "{:.3f}"), fmt(b, "{:.3f}"), ""])
    print(f"| {m} | " + " | ".join(cells) + " |")

print("\nRate (bits per input vertex) at equal PSNR, ooc / Draco = ratio (target: ratio <= 0.25 in 60-75 dB):\n")
print("| mesh | " + " | ".join(f"{p} dB" for p in PSNRS) + " |")
print("|---|" + "---:|" * len(PSNRS))
ratios = {}
for m in meshes:
    cells = []
    for p in PSNRS:
        a, b = rate_at(fronts[m, "ooc"], p), rate_at(fronts[m, "draco"], p)
        q = a / b if a is not None and b is not None else None
        ratios[m, p] = q
        cells.append(f"{fmt(a, '{:.3f}')} / {fmt(b, '{:.3f}')} = **{fmt(q, '{:.3f}')}**")
        rows.append([m, "rate_at_psnr", p, fmt(a, "{:.4f}"), fmt(b, "{:.4f}"), fmt(q, "{:.4f}")])
    print(f"| {m} | " + " | ".join(cells) + " |")
def geomean(p):
    vals = [ratios[m, p] for m in meshes if ratios[m, p]]
    if not vals:
        return "—"
    return f"**{math.exp(sum(map(math.log, vals)) / len(vals)):.3f}** ({len(vals)} of {len(meshes)} meshes)"
print("| geometric mean of the meshes reached | " + " | ".join(geomean(p) for p in PSNRS) + " |")

ceil = {r["mesh"]: r for r in read(ceiling_csv)}
print("\nEnds of each sweep, and the remeshing ceiling (ooc-remesh output against the input):\n")
print("| mesh | ooc range bpv | ooc range dB | Draco range bpv | Draco range dB | remesh ceiling dB |")
print("|---|---:|---:|---:|---:|---:|")
for m in meshes:
    o, d = fronts[m, "ooc"], fronts[m, "draco"]
    c = ceil.get(m)
    print(f"| {m} | {o[0][0]:.2f}–{o[-1][0]:.2f} | {o[0][1]:.1f}–{o[-1][1]:.1f} | {d[0][0]:.2f}–{d[-1][0]:.2f} | "
          f"{d[0][1]:.1f}–{d[-1][1]:.1f} | {c['remesh_psnr_db'] if c else '—'} |")
    if c:
        rows.append([m, "remesh_ceiling", "", c["remesh_psnr_db"], "", ""])

print(f"\nEncode wall time, side by side ({cores} cores; ooc-build with all cores and with --threads 1, draco_encoder is single-threaded):\n")
print("| mesh | faces | ooc-build quality | ooc s | ooc faces/s | ooc 1 thread s | 1 thread faces/s | draco qp | draco s | draco faces/s | ooc / draco time |")
print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
for t in read(timing_csv):
    f = int(t["faces"]); ow, o1, dw = (max(float(t[k]), 0.005) for k in ("ooc_wall_s", "ooc_1t_wall_s", "draco_wall_s"))
    print(f"| {t['mesh']} | {f:,} | {t['ooc_quality']} | {ow:.2f} | {f / ow:,.0f} | {o1:.2f} | {f / o1:,.0f} | "
          f"{t['draco_qp']} | {dw:.2f} | {f / dw:,.0f} | {ow / dw:.1f} |")
    rows.append([t["mesh"], "encode_wall_s", "", t["ooc_wall_s"], t["draco_wall_s"], f"{ow / dw:.4f}"])

with open(out_csv, "w", newline="") as f:
    w = csv.writer(f)
    w.writerow(["mesh", "measure", "at", "ooc", "draco", "ratio"])
    w.writerows(rows)
if dropped:
    print("\nPoints off the Pareto front (a cheaper point of the same codec has a higher PSNR), not interpolated:")
    for d in dropped:
        print(f"- {d}")
if failed:
    print("\nFailed runs: " + ", ".join(failed))
EOF
"$plot_python" - "$points" "$ceiling" "$root/docs/rd$tag.png" <<'EOF'
import csv, math, os, sys
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import matplotlib.ticker
points_csv, ceiling_csv, out_png = sys.argv[1:]
with open(points_csv) as f:
    rows = [r for r in csv.DictReader(f) if r["psnr_db"] not in ("", "failed")]
with open(ceiling_csv) as f:
    ceiling = {r["mesh"]: float(r["remesh_psnr_db"]) for r in csv.DictReader(f) if r["remesh_psnr_db"]}
meshes = list(dict.fromkeys(r["mesh"] for r in rows))
if meshes:
    cols = min(3, len(meshes))
    nrows = math.ceil(len(meshes) / cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(4.6 * cols, 3.8 * nrows), squeeze=False)
    style = {"ooc": ("tab:blue", "o", "ooc"), "draco": ("tab:orange", "s", "Draco -cl 10")}
    for ax, mesh in zip(axes.flat, meshes):
        for codec, (colour, marker, label) in style.items():
            pts = sorted((float(r["bpv"]), float(r["psnr_db"])) for r in rows if r["mesh"] == mesh and r["codec"] == codec)
            front, best = [], -math.inf
            for p in pts:
                if p[1] > best:
                    front.append(p)
                    best = p[1]
            ax.plot([p[0] for p in pts], [p[1] for p in pts], marker, color=colour, alpha=0.35, markersize=4)
            ax.plot([p[0] for p in front], [p[1] for p in front], "-" + marker, color=colour, markersize=4, label=label)
        if mesh in ceiling:
            ax.axhline(ceiling[mesh], color="gray", linestyle="--", linewidth=1, label="remeshing ceiling")
        ax.axhspan(60, 75, color="green", alpha=0.06, label="target band 60-75 dB")
        ax.set_xscale("log")
        ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}"))
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xticks([0.25, 0.5, 1, 2, 4, 8, 16])
        ax.set_title(mesh)
        ax.set_xlabel("bits per input vertex (whole file)")
        ax.set_ylabel("PSNR (dB, symmetric RMS)")
        ax.grid(True, which="both", alpha=0.3)
    for ax in list(axes.flat)[len(meshes):]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(out_png + ".tmp.png", dpi=110)
    os.replace(out_png + ".tmp.png", out_png)
    print(f"plot: {out_png}")
EOF
echo
echo "Every point: $points; interpolated values: $results/rd$tag.csv. '—': the value is outside the sweep (no extrapolation)."
