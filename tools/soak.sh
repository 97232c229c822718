#!/usr/bin/env bash
# Memory soak of the replay (issue 9, "resource bounds"): a long dynavig-sim drive (default 20 minutes of
# simulated time, urban scenario) replayed with dynavig-replay while this script samples the replay
# process's /proc status once a second: VmRSS (resident now), VmHWM (peak resident so far) and how far the
# replay has got in simulated time (the last line of OUT/replay/camera.tum, which the replay flushes as each
# frame's estimate becomes final, minus the first). At the end it prints VmRSS and VmHWM when the replay
# passed 1, 5, 10 and 20 minutes (and the minutes given) of simulated time, the rows of bench/RESULTS.md.
#
#   tools/soak.sh [MINUTES (20)] [OUT (/tmp/dynavig-soak)]
#   env: DYNAVIG_BIN (default build/bin), DYNAVIG_SOAK_KEEP_SIM=1 reuses OUT/sim when its frame count matches.
#
# The sequence is written to OUT/sim first, outside the repository (about 0.45 MB a frame: 10 minutes are ~5900
# frames, 2.6 GB; the renderer takes ~80 ms of CPU a frame); the samples go to OUT/rss.tsv (wall s, simulated s,
# VmRSS kB, VmHWM kB).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
minutes=${1:-20}
out=${2:-/tmp/dynavig-soak}
bin=${DYNAVIG_BIN:-$root/build/bin}
[[ -x $bin/dynavig-sim && -x $bin/dynavig-replay ]] || { echo "soak.sh: $bin/dynavig-sim or dynavig-replay missing (build first)" >&2; exit 1; }
# Frames are 0.1036 s apart on average (sim/sequence.hpp); 10 s more so that the last mark is sampled while the
# replay still runs (the last window's poses are written only as it exits).
frames=$(awk -v m="$minutes" 'BEGIN { printf "%d", (m * 60 + 10) / 0.1036 }')
mkdir -p "$out"

have=$(ls "$out/sim/image_02/0000" 2>/dev/null | wc -l || true)
if [[ ${DYNAVIG_SOAK_KEEP_SIM:-0} == 1 && $have == "$frames" ]]; then
  echo "soak.sh: reusing $out/sim ($frames frames)" >&2
else
  rm -rf "$out/sim"
  echo "soak.sh: writing $frames frames ($minutes min) of dynavig-sim urban to $out/sim" >&2
  /usr/bin/time -f "soak.sh: dynavig-sim %e s, peak RSS %M kB" "$bin/dynavig-sim" --out "$out/sim" --scenario urban \
    --seed 1 --frames "$frames" --quiet
fi

rm -rf "$out/replay"
mkdir -p "$out/replay"
"$bin/dynavig-replay" --data "$out/sim" --raw "$out/sim/raw/0000" --seq 0000 --out "$out/replay" --gnss-sigma 0.05 \
  --quiet 2>"$out/replay.log" &
pid=$!
start=$(date +%s)
printf 'wall_s\tsim_s\tvm_rss_kb\tvm_hwm_kb\n' >"$out/rss.tsv"
while kill -0 "$pid" 2>/dev/null; do
  status=$(cat "/proc/$pid/status" 2>/dev/null || true)
  rss=$(awk '/^VmRSS:/ { print $2 }' <<<"$status")
  hwm=$(awk '/^VmHWM:/ { print $2 }' <<<"$status")
  sim_s=$(awk 'NR == 1 { t0 = $1 } { t = $1 } END { if (NR) printf "%.1f", t - t0; else print 0 }' "$out/replay/camera.tum" 2>/dev/null || echo 0)
  [[ -n $rss ]] && printf '%d\t%s\t%s\t%s\n' "$(( $(date +%s) - start ))" "$sim_s" "$rss" "$hwm" >>"$out/rss.tsv"
  sleep 1
done
wait "$pid" && rc=0 || rc=$?
tail -n 3 "$out/replay.log" >&2
[[ $rc == 0 ]] || { echo "soak.sh: dynavig-replay failed (exit $rc), see $out/replay.log" >&2; exit 1; }

echo "simulated min | replay wall s | VmRSS MB | VmHWM (peak) MB"
for mark in 1 5 10 20 "$minutes"; do
  awk -v m="$mark" -F'\t' 'NR > 1 && $2 >= m * 60 { printf "%s | %d | %.1f | %.1f\n", m, $1, $3 / 1024, $4 / 1024; exit }' "$out/rss.tsv"
done | sort -un
awk -F'\t' 'NR > 1 { r = $3; h = $4 } END { printf "end: VmRSS %.1f MB, VmHWM %.1f MB\n", r / 1024, h / 1024 }' "$out/rss.tsv"
grep -o '"skipped_frames": \[[^]]*\]' "$out/replay/metrics.json" | head -c 300 || true
echo
