#!/usr/bin/env bash
# The README's main job: installs missing Debian packages, builds, and replays the embedded default
# sequence (written by dynavig-sim) through dynavig-replay, then prints where the outputs went.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build_dir=${DYNAVIG_BUILD_DIR:-$root/build}
out_dir=${DYNAVIG_OUT_DIR:-$root/out}
"$root/tools/setup.sh" all
"$root/tools/build.sh"
bin=$build_dir/bin
mkdir -p "$out_dir"

# The embedded default: a synthetic urban sequence in KITTI's layout, written by dynavig-sim.
sim_dir=$out_dir/sim
"$bin/dynavig-sim" --out "$sim_dir" --seq 0000 --scenario urban --seed 1 --frames 100
echo "run: synthetic sequence 0000 (KITTI layout) in $sim_dir"
"$bin/dynavig-replay" --data "$sim_dir" --raw "$sim_dir/raw/0000" --seq 0000 --out "$out_dir/replay"
echo "run: replay outputs in $out_dir/replay (camera.tum, camera.kitti, objects/, gt/, metrics.json, report.png)"
