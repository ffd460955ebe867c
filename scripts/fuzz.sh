#!/usr/bin/env bash
# Fuzzes the file readers (docs/testing.md): configures build-fuzz/ with clang and -DQUADJOULE_FUZZ=ON,
# builds the libFuzzer targets of fuzz/ (ASan + UBSan) and runs each one for SECONDS (default 60), one
# after the other, from its seed corpus fuzz/corpus/TARGET/ with the dictionary fuzz/dict/TARGET.dict.
#
#   bash scripts/fuzz.sh [SECONDS] [TARGET...]     TARGET: params_yaml controller_yaml mission_yaml
#                                                   qgc_plan tune_space_yaml csv plan_json plan_summary
#                                                   tune_checkpoint report_json (default: all)
#
# New corpus entries go to build-fuzz/corpus/TARGET/ (the seeds in fuzz/ are not touched), each run's log to
# build-fuzz/fuzz-TARGET.log, an input that breaks a reader to build-fuzz/artifacts/TARGET-crash-*
# (replay: build-fuzz/fuzz/fuzz_TARGET FILE). Exit status 1 if any target found something.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
seconds="${1:-60}"
[ $# -gt 0 ] && shift
all=(params_yaml controller_yaml mission_yaml qgc_plan tune_space_yaml csv plan_json plan_summary tune_checkpoint report_json)
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=("${all[@]}")

bash "$root/scripts/setup.sh"
build="${BUILD_DIR:-$root/build-fuzz}"
cmake -S "$root" -B "$build" -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
  -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g" -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g" \
  -DQUADJOULE_FUZZ=ON -DQUADJOULE_BUILD_TESTS=OFF -DQUADJOULE_BUILD_BENCH=OFF -DQUADJOULE_BUILD_PYTHON=OFF \
  -DQUADJOULE_WITH_MPI=OFF >/dev/null
cmake --build "$build" -j "$(nproc)" --target quadjoule_fuzzers

export ASAN_OPTIONS="halt_on_error=1:detect_leaks=1"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1"
failed=()
printf '%-16s %10s %10s %8s %8s  %s\n' target seconds execs exec/s corpus result
for t in "${targets[@]}"; do
  exe="$build/fuzz/fuzz_$t"
  [ -x "$exe" ] || { echo "fuzz.sh: no target '$t' (have: ${all[*]})" >&2; exit 2; }
  mkdir -p "$build/corpus/$t" "$build/artifacts"
  log="$build/fuzz-$t.log"
  start=$SECONDS
  result=ok
  # -timeout: an input that takes 10 s is a hang; -rss_limit_mb: one that needs 2 GB is a bug too.
  "$exe" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
    -dict="$root/fuzz/dict/$t.dict" -artifact_prefix="$build/artifacts/$t-" \
    "$build/corpus/$t" "$root/fuzz/corpus/$t" >"$log" 2>&1 || { result="FOUND (see $log)"; failed+=("$t"); }
  execs="$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)"
  rate="$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1)"
  corpus="$(find "$build/corpus/$t" "$root/fuzz/corpus/$t" -type f | wc -l)"
  printf '%-16s %10s %10s %8s %8s  %s\n' "$t" "$((SECONDS - start))" "${execs:--}" "${rate:--}" "$corpus" "$result"
done
if [ ${#failed[@]} -gt 0 ]; then
  echo "fuzz.sh: findings in: ${failed[*]}; inputs in $build/artifacts/" >&2
  exit 1
fi
