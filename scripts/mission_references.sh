#!/usr/bin/env bash
# Regenerates tests/data/mission_references.json: every mission of bench/missions planned once on
# presets/drag_model.yaml at mesh tolerance 1e-7 with no time limit, the converged energies the suite's benchmark
# mission tests compare with (to 0.1 %). Run after a deliberate model change, and say so in the commit.
# With mission files as arguments, only their entries are replaced.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
exe="${BUILD_DIR:-$root/build}/quadjoule"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
# With no arguments, every mission of the set (a quoted "${@:-.../*.yaml}" would not expand the glob).
[ $# -eq 0 ] && set -- "$root"/bench/missions/*.yaml
for m in "$@"; do
  n="$(basename "$m" .yaml)"
  if ! "$exe" plan --mission "$m" --tolerance 1e-7 --time-limit 0 --max-mesh-iterations 30 --params "$root/presets/drag_model.yaml" --json --out "$tmp/$n" > "$tmp/$n.json"; then
    echo "mission_references.sh: planning $m failed; nothing written" >&2
    exit 1
  fi
done
python3 - "$tmp" "$root/tests/data/mission_references.json" <<'PY'
import json, os, sys
tmp, out = sys.argv[1], sys.argv[2]
# Missions named on the command line replace their entries; the others (and the notes) are kept.
old = json.load(open(out)) if os.path.exists(out) else {}
ms = old.get("missions", {})
for f in sorted(os.listdir(tmp)):
    if f.endswith('.json'):
        j = json.load(open(os.path.join(tmp, f)))
        if j["status"] != "solved":  # not a converged reference: any old entry is kept
            print(f"{f[:-5]}: {j['status']} ({j['message']}); no reference written", file=sys.stderr)
            continue
        ms[f[:-5]] = {"status": j["status"], "tf_s": j["tf_s"], "energy_J": j["energy_J"], "mesh_error": j["mesh_error"], "nodes": j["nodes"]}
doc = {"made_by": old.get("made_by", "bash scripts/mission_references.sh (quadjoule plan --tolerance 1e-7 --time-limit 0, presets/drag_model.yaml)"),
       "units": old.get("units", {"tf_s": "s", "energy_J": "J"}), "missions": ms}
tmpname = out + ".tmp"
with open(tmpname, "w") as fh:
    json.dump(doc, fh, indent=2)
    fh.write("\n")
os.replace(tmpname, out)
PY
echo "wrote $root/tests/data/mission_references.json"
