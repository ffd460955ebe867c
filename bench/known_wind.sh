#!/usr/bin/env bash
# Re-planning against a plan made knowing the wind beforehand (the target "within 2 %", docs/replan.md).
# The 5 m/s unknown-wind case (default mission, drag model, a 5 m/s steady wind from a random direction
# per run that the first plan does not know, moderate turbulence, sensors and the Kalman filter) is flown
# with `mc --replan` for the first N runs. Then, per run, the default mission is planned knowing that
# run's steady wind (mission `wind:`) and flown on the same run (`mc --plan ... --replay I --wind 0`: the
# plan's wind blows in every flight of it, and the run's seed gives the same turbulence and sensor noise).
# Writes OUT/known_wind.csv (one row per run, energies at completion [J], completion times [s] and energies
# at arrival [J] of the three flights; -1: did not complete) and prints the sums over the runs where all
# three completed.
# --calm: the same steady wind with no turbulence and exact measurements (no sensors, no filter), the
# part of the gap that re-planning itself leaves (docs/replan.md).
# Usage: bench/known_wind.sh [-n N] [--seed S] [--build DIR] [--out DIR] [--rotor-accel-weight W] [--calm]
#        [-- extra mc flags, e.g. --replan-wind-angle 40]   (defaults: 100 runs, seed 1616, build,
#        /tmp/quadjoule-known-wind, weight 0; the weight goes to every plan and re-plan, docs/planner.md)
# Exit codes: 0 done, 2 bad arguments, 3 the Monte Carlo failed to run.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
n=100 seed=1616 build="$here/build" out=/tmp/quadjoule-known-wind weight=0 calm=0
extra=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    -n) n="${2:?-n needs a value}"; shift 2 ;;
    --seed) seed="${2:?--seed needs a value}"; shift 2 ;;
    --build) build="${2:?--build needs a value}"; shift 2 ;;
    --out) out="${2:?--out needs a value}"; shift 2 ;;
    --rotor-accel-weight) weight="${2:?--rotor-accel-weight needs a value}"; shift 2 ;;
    --calm) calm=1; shift ;;
    --) shift; extra=("$@"); break ;;
    -h|--help) sed -n '2,16p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "known_wind.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
[[ "$n" =~ ^[1-9][0-9]*$ ]] || { echo "known_wind.sh: -n '$n' is not a positive integer" >&2; exit 2; }
q="$build/quadjoule" wind=5  # m/s, the case's steady wind
params=(--params "$here/presets/drag_model.yaml" --rotor-accel-weight "$weight")
common=("${params[@]}" --seed "$seed")
[[ $calm == 1 ]] || common+=(--turbulence moderate --sensors)
mkdir -p "$out"
"$q" mc -n "$n" "${common[@]}" --wind "$wind" --replan "${extra[@]}" --out "$out/mc" > "$out/mc.txt" 2>&1 ||
  { echo "known_wind.sh: mc failed: $(tail -1 "$out/mc.txt")" >&2; exit 3; }
tmp="$out/known_wind.csv.tmp"
echo "run,wind_x_mps,wind_y_mps,energy_known_J,completion_known_s,energy_replan_J,completion_replan_s,energy_once_J,completion_once_s,arrival_energy_known_J,arrival_energy_replan_J,arrival_energy_once_J" > "$tmp"
python3 - "$out/mc/mc.csv" "$wind" > "$out/runs.txt" <<'PY'
import csv, math, sys
rows = csv.DictReader(l for l in open(sys.argv[1]) if not l.startswith('#'))
speed = float(sys.argv[2])
for r in rows:
    d = float(r['wind_direction_rad'])
    print(r['run'], repr(speed * math.cos(d)), repr(speed * math.sin(d)), r['energy_at_completion_J'], r['completion_time_s'],
          r['energy_at_completion_once_J'], r['completion_time_once_s'], r['energy_at_arrival_J'], r['energy_at_arrival_once_J'])
PY
while read -r run wx wy er tr eo to ar ao; do
  printf '# the default mission in run %s'"'"'s steady wind [m/s]\nwind: [%s, %s, 0]\n' "$run" "$wx" "$wy" > "$out/mission_$run.yaml"
  ek=-1 tk=-1 ak=-1
  if "$q" plan "${params[@]}" --mission "$out/mission_$run.yaml" --out "$out/plan_$run" > "$out/plan_$run.txt" 2>&1 &&
     "$q" mc -n "$n" "${common[@]}" --wind 0 --plan "$out/plan_$run" --replay "$run" --out "$out/flight_$run" > "$out/flight_$run.txt" 2>&1; then
    read -r ek tk ak < <(python3 -c "import json,sys; j=json.load(open(sys.argv[1])); c=j['completed']; print(j['energy_at_completion_J'] if c else -1, j['completion_time_s'] if c else -1, j['energy_at_arrival_J'] if c else -1)" "$out/flight_$run/track.json")
  fi
  echo "$run,$wx,$wy,$ek,$tk,$er,$tr,$eo,$to,$ak,$ar,$ao" >> "$tmp"
done < "$out/runs.txt"
mv "$tmp" "$out/known_wind.csv"
python3 - "$out/known_wind.csv" <<'PY'
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
done = [r for r in rows if min(float(r[k]) for k in ('completion_known_s', 'completion_replan_s', 'completion_once_s')) >= 0]
s = lambda k: sum(float(r[k]) for r in done)
ek, er, eo = s('energy_known_J'), s('energy_replan_J'), s('energy_once_J')
print(f"{len(rows)} runs, {sum(float(r['completion_known_s']) >= 0 for r in rows)} completed by the plan made knowing the wind; "
      f"over the {len(done)} that all three flights completed:")
print(f"  plan knowing the wind {ek:.0f} J, {s('completion_known_s'):.1f} s of flight in all")
print(f"  re-planning           {er:.0f} J ({100 * (er / ek - 1):+.2f} %), {s('completion_replan_s'):.1f} s")
print(f"  the plan made once    {eo:.0f} J ({100 * (eo / ek - 1):+.2f} %), {s('completion_once_s'):.1f} s")
ak, ar, ao = s('arrival_energy_known_J'), s('arrival_energy_replan_J'), s('arrival_energy_once_J')
print(f"  to arrival (first within 5 cm of the goal): knowing the wind {ak:.0f} J, re-planning {ar:.0f} J "
      f"({100 * (ar / ak - 1):+.2f} %), the plan made once {ao:.0f} J ({100 * (ao / ak - 1):+.2f} %)")
print(f"wrote {sys.argv[1]}")
PY
