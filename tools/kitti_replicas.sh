#!/usr/bin/env bash
# KITTI replicas (issue 8): for every tracking sequence of ../shared/data/kitti/tracking with oxts, calib and
# labels, renders a replica with `dynavig-sim --from-kitti` (real trajectory, labels, calibration and frame
# times; rendered images, IMU synthesised from the trajectory), replays it with `dynavig-replay` twice (label
# boxes as detections, then the real RRC detector's boxes), evaluates ORB-SLAM3 stereo on the same sequence
# with dynavig-eval, and writes docs/RESULTS.md (tools/kitti_results.py).
#   tools/kitti_replicas.sh [BUILD_DIR] [OUT_DIR] [SSSS ...]   (default: every sequence)
# Environment: DYNAVIG_GNSS_SIGMA (default 0.5 m, the replay's default), DYNAVIG_RESULTS (default docs/RESULTS.md),
# DYNAVIG_GNSS_SWEEP (default "0.1 0.2"; "" for none): further GNSS sigmas each sequence is replayed at with the
# label boxes, for RESULTS.md's table of the errors against the GNSS noise.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bin=${1:-$root/build}/bin
out=${2:-$root/out/kitti-replicas}
shift $(( $# > 2 ? 2 : $# ))
data=$root/../shared/data/kitti/tracking
if [[ ! -d $data/oxts ]]; then
  echo "SKIPPED: $data not found (real KITTI data lives in ../shared/data beside the clone)" >&2
  exit 0
fi
for b in dynavig-sim dynavig-replay dynavig-eval dynavig-kitti-gt; do
  [[ -x $bin/$b ]] || { echo "kitti_replicas: $bin/$b missing: build first (tools/build.sh)" >&2; exit 2; }
done
sigma=${DYNAVIG_GNSS_SIGMA:-0.5}
read -r -a sweep <<< "${DYNAVIG_GNSS_SWEEP-0.1 0.2}"
seqs=("$@")
if (( ${#seqs[@]} == 0 )); then
  for f in "$data"/label_02/*.txt; do
    s=$(basename "$f" .txt)
    [[ -f $data/oxts/$s.txt && -f $data/calib/$s.txt ]] && seqs+=("$s")
  done
fi
mkdir -p "$out"
for s in "${seqs[@]}"; do
  sim=$out/sim/$s
  # A finished replica is reused (dynavig-sim is deterministic: same arguments, same bytes).
  if [[ ! -f $sim/replica.done ]]; then
    rm -rf "$sim"
    echo "kitti_replicas: $s: rendering the replica" >&2
    "$bin/dynavig-sim" --from-kitti "$data" --seq "$s" --out "$sim" --quiet
    touch "$sim/replica.done"
  fi
  for det in labels rrc; do
    src=labels
    [[ $det == rrc ]] && src=rrc:$data/detections/rrc
    echo "kitti_replicas: $s: replay with $det detections" >&2
    "$bin/dynavig-replay" --data "$sim" --raw "$sim/raw/$s" --seq "$s" --detections "$src" \
      --gnss-sigma "$sigma" --out "$out/$det/$s" --quiet
  done
  for g in "${sweep[@]}"; do
    echo "kitti_replicas: $s: replay with labels detections at GNSS sigma $g m" >&2
    "$bin/dynavig-replay" --data "$sim" --raw "$sim/raw/$s" --seq "$s" --detections labels \
      --gnss-sigma "$g" --out "$out/gnss/$g/$s" --quiet
  done
  peer=$data/peers/orbslam3-stereo/$s.txt
  if [[ -f $peer ]]; then
    mkdir -p "$out/orbslam3"
    "$bin/dynavig-kitti-gt" --data "$data" --seq "$s" --format kitti --relative --out "$out/orbslam3/$s.gt.kitti"
    "$bin/dynavig-eval" --gt "$out/orbslam3/$s.gt.kitti" --est "$peer" --format kitti --align se3 --delta 1 \
      --unit frame > "$out/orbslam3/$s.json"
  fi
done
python3 "$root/tools/kitti_results.py" "$out" "${DYNAVIG_RESULTS:-$root/docs/RESULTS.md}" "$sigma" "${sweep[@]}"
