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

if [[ -x $bin/dynavig-sim && -x $bin/dynavig-replay ]]; then
  "$bin/dynavig-sim" --out "$out_dir/sim" --seq 0000
  "$bin/dynavig-replay" --data "$out_dir/sim" --raw "$out_dir/sim/raw/0000" --seq 0000 --out "$out_dir/replay"
  echo "run: outputs in $out_dir/replay"
  exit 0
fi

# Until the simulator and the replay exist (issues 5 and 8), run what does exist and say so.
echo "run: dynavig-sim and dynavig-replay are not built yet; running what exists instead:"
ran=0
if [[ -x $bin/dynavig-bench-solver ]]; then
  "$bin/dynavig-bench-solver" --benchmark_filter='Window10/' --benchmark_out="$out_dir/bench-solver.json" \
    --benchmark_out_format=json
  echo "run: solver benchmark results in $out_dir/bench-solver.json"
  ran=1
fi
if [[ -x $bin/test_lie ]]; then
  "$bin/test_lie" --reporters=console --out="$out_dir/test_lie.txt" >/dev/null
  tail -n 3 "$out_dir/test_lie.txt"
  echo "run: Lie-group test report in $out_dir/test_lie.txt"
  ran=1
fi
((ran)) || { echo "run: nothing to run" >&2; exit 1; }
