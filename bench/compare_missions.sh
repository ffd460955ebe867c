#!/usr/bin/env bash
# Least energy against minimum snap and the trapezoid on the mission benchmark set (docs/compare.md):
# `quadjoule compare` on every bench/missions/*.yaml with the drag model, nominal flights only, and one line
# per mission with the savings (planned / flown to completion) at equal duration and at free time.
# Usage: bench/compare_missions.sh [BUILD_DIR] [OUT_DIR]   (default: build, /tmp/quadjoule-compare-missions)
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$here/build}"
out="${2:-/tmp/quadjoule-compare-missions}"
mkdir -p "$out"
printf '%-20s %s\n' "mission" "saving of least energy over each baseline [%], planned / flown"
for mission in "$here"/bench/missions/*.yaml; do
  name="$(basename "$mission" .yaml)"
  if ! "$build/quadjoule" compare --mission "$mission" --params "$here/presets/drag_model.yaml" --runs 0 --front 0 \
      --tolerance 1e-5 --time-limit 60 --quiet --out "$out/$name" > "$out/$name.txt" 2>&1; then
    printf '%-20s compare failed: %s\n' "$name" "$(tail -1 "$out/$name.txt")"
    continue
  fi
  printf '%-20s %s\n' "$name" "$(grep -E '^  vs ' "$out/$name.txt" | sed -E 's/^  vs +//; s/ +/ /g' | paste -sd ';' -)"
done
