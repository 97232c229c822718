#!/usr/bin/env bash
# The README's test command: installs missing Debian packages, builds, runs the whole suite with ctest.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build_dir=${DYNAVIG_BUILD_DIR:-$root/build}
"$root/tools/setup.sh" all
"$root/tools/build.sh"
if [[ ! -d "$root/../shared/data" ]]; then
  echo "test: WARNING: ../shared/data is absent; the tests on real KITTI / BAL data will say they skipped" >&2
fi
cd "$build_dir"
ctest --output-on-failure -j"${DYNAVIG_JOBS:-$(nproc)}"
