#!/usr/bin/env bash
# The README's "Plan your own mission" example runs as printed.
#   tests/readme_own_mission.sh QUADJOULE_EXECUTABLE SOURCE_DIR SCRATCH_DIR
# Extracts the YAML between <!-- own-mission:yaml --> and <!-- /own-mission:yaml --> and checks that it is
# byte-identical to examples/own_mission.yaml; extracts the command lines between <!-- own-mission:commands -->
# and <!-- /own-mission:commands --> and runs each in SCRATCH_DIR exactly as printed, with only the leading
# `build/quadjoule` replaced by QUADJOULE_EXECUTABLE (examples/ and presets/ are linked into SCRATCH_DIR so
# the printed paths resolve). Fails if the YAML differs, a command fails, or a command's output is missing.
set -euo pipefail
[ $# -eq 3 ] || { echo "usage: $0 QUADJOULE_EXECUTABLE SOURCE_DIR SCRATCH_DIR" >&2; exit 2; }
exe="$(cd "$(dirname "$1")" && pwd)/$(basename "$1")"; src="$(cd "$2" && pwd)"; scratch="$3"
readme="$src/README.md"
fail() { echo "readme_own_mission: $*" >&2; exit 1; }

# The lines inside the fenced block between two markers (fence lines dropped).
block() {
  awk -v first="<!-- $1 -->" -v last="<!-- /$1 -->" '
    $0 == first { inside = 1; next }
    $0 == last { inside = 0; next }
    inside && /^```/ { fence = !fence; next }
    inside && fence { print }' "$readme"
}

rm -rf "$scratch"; mkdir -p "$scratch"
block own-mission:yaml > "$scratch/readme_yaml.txt"
[ -s "$scratch/readme_yaml.txt" ] || fail "README.md has no YAML between <!-- own-mission:yaml --> markers"
cmp -s "$scratch/readme_yaml.txt" "$src/examples/own_mission.yaml" ||
  { diff "$scratch/readme_yaml.txt" "$src/examples/own_mission.yaml" >&2 || true
    fail "the README's mission YAML is not examples/own_mission.yaml byte for byte"; }

block own-mission:commands | grep -v '^[[:space:]]*\(#\|$\)' > "$scratch/readme_commands.txt" || true
[ -s "$scratch/readme_commands.txt" ] || fail "README.md has no commands between <!-- own-mission:commands --> markers"

ln -s "$src/examples" "$scratch/examples"
ln -s "$src/presets" "$scratch/presets"
cd "$scratch"
n=0
while IFS= read -r line; do
  n=$((n + 1))
  case "$line" in
    "build/quadjoule "*) ;;
    *) fail "command $n does not start with build/quadjoule: $line" ;;
  esac
  args="${line#build/quadjoule }"
  echo "readme_own_mission: [$n] quadjoule $args"
  # shellcheck disable=SC2086  # the arguments are split as the shell the README shows would split them
  eval "\"\$exe\" $args" </dev/null || fail "command $n failed (exit $?): $line"
  # The files each subcommand is documented to write (docs/formats.md).
  read -r -a words <<< "$args"
  out=""
  for ((i = 0; i < ${#words[@]}; i++)); do
    [ "${words[$i]}" = "--out" ] && out="${words[$((i + 1))]:-}"
  done
  case "${words[0]}" in
    plan) expect=(plan.json plan.csv plan_trajectory.json) ;;
    track) expect=(track.json track.csv controller.yaml) ;;
    compare) expect=(compare.json compare.csv compare_front.csv) ;;
    report) out="${out:-${words[1]}/report}"; expect=(index.html) ;;
    *) expect=() ;;
  esac
  for f in "${expect[@]}"; do
    [ -s "$out/$f" ] || fail "command $n wrote no $out/$f: $line"
  done
done < "$scratch/readme_commands.txt"
echo "readme_own_mission: $n commands ran as printed"
