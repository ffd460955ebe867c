#!/usr/bin/env bash
# Checksums of what the planner and the flights produce, to show that a change of code structure left
# behaviour bit-identical: every mission of bench/missions planned on presets/drag_model.yaml (no time
# limit, so no wall clock enters), the default mission on the built-in model, seeded flights (track with
# both presets and on sensors, a small Monte Carlo of the robustness case, one with re-planning) and a
# compare run. Prints one line `NAME SHA256` per output; diff the output of two builds.
#
#   bash bench/behaviour_checksums.sh [QUADJOULE_EXE] [SCRATCH_DIR]   (defaults: build/quadjoule, a temp dir)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
exe="${1:-$root/build/quadjoule}"
work="${2:-$(mktemp -d)}"
mkdir -p "$work"
sum() { printf '%s %s\n' "$1" "$(sha256sum "$2" | cut -d' ' -f1)"; }
# Drops the columns that hold wall-clock measurements (solve times, latencies) from a CSV.
strip_timing() { python3 - "$1" <<'PY'
import csv, sys
rows = list(csv.reader(open(sys.argv[1])))
keep = [i for i, h in enumerate(rows[0]) if not any(w in h for w in ("time_ms", "latency", "solve_s", "wall", "_us"))]
w = csv.writer(sys.stdout, lineterminator="\n")
for r in rows:
    w.writerow([r[i] for i in keep if i < len(r)])
PY
}
drag="$root/presets/drag_model.yaml"
for m in "$root"/bench/missions/*.yaml; do
  n="$(basename "$m" .yaml)"
  "$exe" plan --mission "$m" --params "$drag" --time-limit 0 --out "$work/plan-$n" >/dev/null || true
  [ -f "$work/plan-$n/plan_trajectory.json" ] && sum "plan/$n" "$work/plan-$n/plan_trajectory.json" || echo "plan/$n none"
done
"$exe" plan --time-limit 0 --out "$work/plan-default" >/dev/null
sum plan/default-built-in "$work/plan-default/plan_trajectory.json"
sum plan/default-built-in.csv "$work/plan-default/plan.csv"
for args in "--preset default" "--preset seed" "--sensors"; do
  n="track$(echo "$args" | tr -d ' -')"
  "$exe" track --plan "$work/plan-default" $args --out "$work/$n" >/dev/null || true
  sum "$n" "$work/$n/track.csv"
done
"$exe" track --mission "$root/bench/missions/default.yaml" --params "$drag" --wind 3 0 0 --turbulence moderate --out "$work/track-wind" >/dev/null || true
sum track-wind "$work/track-wind/track.csv"
"$exe" mc -n 20 --threads 1 --plan "$work/plan-default" --wind 3 --turbulence moderate --mass-scale 1.1 --sensors --seed 7 --out "$work/mc" >/dev/null || true
strip_timing "$work/mc/mc.csv" > "$work/mc.csv"
sum mc "$work/mc.csv"
"$exe" mc -n 4 --threads 1 --params "$drag" --wind 5 --turbulence moderate --sensors --replan --seed 7 --out "$work/mc-replan" >/dev/null || true
strip_timing "$work/mc-replan/mc.csv" > "$work/mc-replan.csv"
sum mc-replan "$work/mc-replan.csv"
"$exe" compare --runs 2 --out "$work/compare" >/dev/null || true
strip_timing "$work/compare/compare.csv" > "$work/compare.csv"
sum compare "$work/compare.csv"
