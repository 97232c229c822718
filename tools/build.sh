#!/usr/bin/env bash
# Configures and builds DynaVIG (Release) into build/ (or $DYNAVIG_BUILD_DIR). Extra arguments go to cmake.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build_dir=${DYNAVIG_BUILD_DIR:-$root/build}
jobs=${DYNAVIG_JOBS:-$(nproc)}
cmake -S "$root" -B "$build_dir" -DCMAKE_BUILD_TYPE="${DYNAVIG_BUILD_TYPE:-Release}" "$@" >/dev/null
cmake --build "$build_dir" -j"$jobs"
