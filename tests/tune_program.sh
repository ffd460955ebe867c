#!/usr/bin/env bash
# `quadjoule tune` runs in the quadjoule-tune program (the one that links pagmo2): the quadjoule program
# itself does not load libpagmo (its static initializers cost a process about 50 ms and 36 MB at start),
# and without quadjoule-tune beside it `quadjoule tune` says so, exit 1 (docs/cli.md).
# Usage: tune_program.sh QUADJOULE QUADJOULE_TUNE WORKDIR
set -u
qj=$1 helper=$2 work=$3
fail() { echo "FAIL: $*"; exit 1; }
ldd "$qj" | grep -q libpagmo && fail "$qj loads libpagmo"
ldd "$helper" | grep -q libpagmo || fail "$helper does not link libpagmo"
rm -rf "$work" && mkdir -p "$work/alone"
cp "$qj" "$work/alone/quadjoule"
out=$("$work/alone/quadjoule" tune --evaluations 16 --out "$work/o" 2>&1)
rc=$?
[ "$rc" -eq 1 ] || fail "without quadjoule-tune beside it: exit $rc, expected 1 ($out)"
echo "$out" | grep -q "cannot run $work/alone/quadjoule-tune" || fail "the message does not name the program: $out"
[ -e "$work/o" ] && fail "it left $work/o"
# A bad flag is refused by quadjoule itself, before quadjoule-tune runs.
out=$("$work/alone/quadjoule" tune --population 2 2>&1)
rc=$?
[ "$rc" -eq 2 ] || fail "--population 2: exit $rc, expected 2 ($out)"
echo "PASS"
