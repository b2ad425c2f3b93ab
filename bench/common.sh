# Shared helpers for the bench/*.sh scripts (sourced).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${OOC_BUILD:-$root/build}"
work="${OOC_BENCH_DIR:-$root/bench/results/work}"
mkdir -p "$work"

# timed LABEL COMMAND...: runs COMMAND under /usr/bin/time -v; sets WALL (s) and PEAK_KB.
timed() {
  local label="$1"; shift
  local log="$work/time-$label.log"
  /usr/bin/time -v "$@" > "$work/out-$label.log" 2> "$log" || { cat "$log" >&2; return 1; }
  WALL=$(awk -F': ' '/Elapsed \(wall clock\)/ {n=split($2,a,":"); s=0; for(i=1;i<=n;i++) s=s*60+a[i]; print s}' "$log")
  PEAK_KB=$(awk -F': ' '/Maximum resident set size/ {print $2}' "$log")
}
mib() { awk -v kb="$1" 'BEGIN {printf "%.1f", kb/1024}'; }
ratio() { awk -v a="$1" -v b="$2" 'BEGIN {printf "%.2f", a/b}'; }

# install_missing WHO LOG PACKAGE...: installs the Debian packages (through sudo unless root), output in LOG;
# nothing when no package is named.
install_missing() {
  local who="$1" log="$2"; shift 2
  (($#)) || return 0
  local sudo=""
  [[ $(id -u) == 0 ]] || sudo="sudo"
  echo "$who: installing $*" >&2
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y "$@" > "$log" 2>&1 || { tail -20 "$log" >&2; exit 1; }
}

# public_meshes NAME_OR_PATH...: sets `inputs` to the given meshes (a name means ../shared/meshes/NAME.ply),
# or to the five public meshes when none is given.
public_meshes() {
  local shared="$root/../shared/meshes"
  inputs=()
  if (($#)); then
    local m
    for m in "$@"; do
      if [[ -f "$m" ]]; then inputs+=("$m"); else inputs+=("$shared/${m%.ply}.ply"); fi
    done
  else
    inputs=("$shared/bunny.ply" "$shared/armadillo_86k.ply" "$shared/horse.ply" "$shared/igea.ply" "$shared/laurana_50k.ply")
  fi
}
