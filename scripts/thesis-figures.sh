#!/usr/bin/env bash
# The thesis's pictures (Taxén 1999, figures 4.1–4.3): fields of cumulus humilis, mediocris and
# congestus over a spectral-synthesis sea. Bakes examples/thesis/figure_4_{1,2,3}.json, renders
# each at the thesis's 540x360 and at 1920x1080, and prints the times beside the thesis's
# (rendered in 400, 2260 and 1432 s on a Pentium 90).
#   scripts/thesis-figures.sh [OUT_DIR]     (default out/thesis; THREADS=N to choose the threads)
# Writes OUT_DIR/figure_4_N.vdb, figure_4_N.png (540x360) and figure_4_N_1080p.png.
# Times are whole processes (start-up, reading, light pass, ocean synthesis, render, PNG), wall
# and CPU (user + system) seconds: on a loaded machine the CPU time is the steadier figure.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
# CLOUDBAKE / CLOUDRENDER name other executables (the tests pass theirs).
bake_exe="${CLOUDBAKE:-build/bake/cloudbake}"
render_exe="${CLOUDRENDER:-build/render/cloudrender}"
if [ ! -x "$bake_exe" ] || [ ! -x "$render_exe" ]; then
  scripts/install-deps.sh
  scripts/build.sh >/dev/null
fi
out="${1:-out/thesis}"
threads="${THREADS:-0}"
mkdir -p "$out"

# run CMD...: run it, set WALL and CPU (user + system) seconds of the whole process.
run() {
  local TIMEFORMAT='%R %U %S' t
  t=$( { time "$@" >/dev/null 2>&1; } 2>&1 ) || { echo "thesis-figures: failed: $*" >&2; "$@"; exit 1; }
  read -r WALL user sys <<<"$t"
  CPU=$(awk -v a="$user" -v b="$sys" 'BEGIN { printf "%.2f", a + b }')
}

declare -A thesis=([1]=400 [2]=2260 [3]=1432)
declare -A species=([1]="cumulus humilis" [2]="cumulus mediocris" [3]="cumulus congestus")
rows=()
for n in 1 2 3; do
  scene="examples/thesis/figure_4_$n.json"
  vdb="$out/figure_4_$n.vdb"
  run "$bake_exe" "$scene" -o "$vdb" --threads "$threads" --quiet
  bake="$WALL ($CPU)"
  run "$render_exe" "$vdb" --scene "$scene" -o "$out/figure_4_$n.png" --threads "$threads" --quiet
  small="$WALL ($CPU)"; ratio=$(awk -v a="${thesis[$n]}" -v b="$WALL" 'BEGIN { printf "%.0f", a / (b > 0 ? b : 0.001) }')
  run "$render_exe" "$vdb" --scene "$scene" -o "$out/figure_4_${n}_1080p.png" --res 1920x1080 --threads "$threads" --quiet
  big="$WALL ($CPU)"
  rows+=("$(printf '| %s | %s | %s | %s | %s | %s× | %s |' "4.$n" "${species[$n]}" "$bake" "$small" "${thesis[$n]}" "$ratio" "$big")")
  echo "thesis-figures: wrote $out/figure_4_$n.png and $out/figure_4_${n}_1080p.png" >&2
done

echo "| figure | clouds | bake, s (CPU s) | render 540x360, s (CPU s) | thesis, Pentium 90, s | faster | render 1920x1080, s (CPU s) |"
echo "|---|---|---:|---:|---:|---:|---:|"
printf '%s\n' "${rows[@]}"
echo "(whole processes, wall and CPU seconds; --threads ${threads} (0: all $(nproc) cores); load average $(cut -d' ' -f1 /proc/loadavg); $(date -u +%Y-%m-%d))"
