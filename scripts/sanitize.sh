#!/usr/bin/env bash
# Sanitizer run (docs/testing.md): builds the project with AddressSanitizer + UndefinedBehaviorSanitizer
# (gcc, -O2, assertions on) in build-asan/ and runs the whole CTest suite; any finding fails the run.
# BUILD_DIR overrides the build directory. With arguments, they select tests for one ctest run with these
# settings instead of the three below (bash scripts/sanitize.sh -R Planner).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/scripts/setup.sh"
build="${BUILD_DIR:-$root/build-asan}"

san="-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all"
# Eigen stops trusting malloc's 16-byte alignment under ASan and switches to its own aligned allocator, so
# an Eigen vector allocated inside Debian's (uninstrumented) libpagmo and freed in our code (pagmo::cmaes's
# inline destructor) is a false heap-buffer-overflow. ASan's malloc is 16-byte aligned on x86-64; with
# assertions on, Eigen checks that on every allocation.
eigen="-DEIGEN_MALLOC_ALREADY_ALIGNED=1"
# Also through the environment: the install test configures a consumer project during the run, and it
# must link the sanitizer runtimes that the installed (instrumented) libraries need.
export CFLAGS="$san" CXXFLAGS="$san $eigen" LDFLAGS="-fsanitize=address,undefined"
# -O2 -g1 without -DNDEBUG: line tables for the reports, Eigen's index and size assertions stay on. (-O1
# made the Eigen-heavy tests 20-30 times slower than Release instead of 5-10 times.)
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_C_FLAGS="$CFLAGS" -DCMAKE_CXX_FLAGS="$CXXFLAGS" \
  -DCMAKE_EXE_LINKER_FLAGS="$LDFLAGS" -DCMAKE_SHARED_LINKER_FLAGS="$LDFLAGS" -DCMAKE_MODULE_LINKER_FLAGS="$LDFLAGS" \
  -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O2 -g1" -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O2 -g1" \
  -DQUADJOULE_BUILD_BENCH=OFF >/dev/null
cmake --build "$build" -j "$(nproc)"

# Any report fails its test: exit code 86 (distinct from the CLI's documented 0-4, so a finding in a
# spawned `quadjoule` cannot pass for an expected exit code). A smaller quarantine and shorter allocation
# stacks keep IPOPT's many large allocations affordable.
export ASAN_OPTIONS="halt_on_error=1:exitcode=86:detect_leaks=1:check_initialization_order=1:strict_init_order=1:quarantine_size_mb=64:malloc_context_size=10"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1:exitcode=86"
# 200 random QPs against IPOPT instead of 1000 (tests/test_qp.cpp): the same code paths, a fifth of the time.
export QUADJOULE_QP_CASES="${QUADJOULE_QP_CASES:-200}"

# Left out: the tests labelled `slow` (tests/CMakeLists.txt): the tuner's outcome over 320 evaluations
# and the mission benchmark set. They repeat code that the other tests run, only longer: 50 s and about
# 3 minutes in Release, far over their timeouts here (docs/testing.md).
# `quadjoule tune` (and `mc` under mpirun) initialises OpenMPI, which leaves ~120 kB in ~3000 allocations at exit from inside
# MPI_Init and its progress thread, in components it has already dlclose()d: LeakSanitizer reports them
# without stacks that a suppression could name. These tests run with ASan and UBSan but without leak
# checking; every other test, including the in-process tuner tests, checks leaks.
mpi='^(TuneCli\.|Report\.TunerConvergenceGetsItsFigure$|MonteCarloCli\.TwoMpiRanksGiveTheOneProcessTable$)'
cd "$build"
[ $# -gt 0 ] && exec ctest --output-on-failure -j "$(nproc)" "$@"
rc=0
ctest --output-on-failure -j "$(nproc)" -LE slow -E "^Python\.|$mpi" || rc=1
ASAN_OPTIONS="$ASAN_OPTIONS:detect_leaks=0" ctest --output-on-failure -j "$(nproc)" -LE slow -R "$mpi" || rc=1

# The Python module is an instrumented extension loaded by an uninstrumented python3: the ASan runtime
# must be preloaded, and leak checking is off because CPython keeps its objects alive at exit by design.
LD_PRELOAD="$(gcc -print-file-name=libasan.so):$(gcc -print-file-name=libubsan.so)" \
ASAN_OPTIONS="$ASAN_OPTIONS:detect_leaks=0" \
  ctest --output-on-failure -R '^Python\.' || rc=1
exit $rc
