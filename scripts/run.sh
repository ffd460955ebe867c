#!/usr/bin/env bash
# README command 1: set up, build, and run `quadjoule` (default: `run`, the default mission end to end).
# Arguments are passed to the quadjoule executable.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/scripts/build.sh" >&2
[ $# -eq 0 ] && set -- run
exec "${BUILD_DIR:-$root/build}/quadjoule" "$@"
