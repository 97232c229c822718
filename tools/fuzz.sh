#!/usr/bin/env bash
# Bounded libFuzzer runs of every reader target in tests/fuzz/ (clang, ASan + UBSan), built into build-fuzz/
# (or $DYNAVIG_FUZZ_BUILD_DIR); each target runs $DYNAVIG_FUZZ_SECONDS seconds (default 30) from a seed
# corpus made here, at run time, from a short dynavig-sim sequence ($DYNAVIG_SIM_BIN, default
# build/bin/dynavig-sim) and from ../shared/data when present (never copied into the repository).
# A crash, a hang (-timeout), an allocation beyond -rss_limit_mb or a violated property fails the run;
# the input is kept as build-fuzz/fuzz-work/artifacts/<target>-crash-* and a one-line reproduction printed.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build_dir=${DYNAVIG_FUZZ_BUILD_DIR:-$root/build-fuzz}
seconds=${DYNAVIG_FUZZ_SECONDS:-30}
jobs=${DYNAVIG_JOBS:-$(nproc)}
sim_bin=${DYNAVIG_SIM_BIN:-$root/build/bin/dynavig-sim}
shared=$root/../shared/data
"$root/tools/setup.sh" all

cmake -S "$root" -B "$build_dir" -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g" -DDYNAVIG_BUILD_FUZZERS=ON -DDYNAVIG_BUILD_TESTS=OFF \
  -DDYNAVIG_BUILD_BENCHMARKS=OFF -DDYNAVIG_BUILD_EXAMPLES=OFF -DDYNAVIG_BUILD_TOOLS=OFF >/dev/null
cmake --build "$build_dir" -j"$jobs"

work=$build_dir/fuzz-work
rm -rf "$work"
mkdir -p "$work/seeds" "$work/corpus" "$work/artifacts"

# seed TARGET FILE [LINES]: the first LINES lines (default 200) of FILE, if it exists, as a seed of TARGET.
seed() {
  [[ -f $2 ]] || return 0
  mkdir -p "$work/seeds/$1"
  head -n "${3:-200}" "$2" >"$work/seeds/$1/$(echo "$2" | tr '/' '_' | tail -c 120)"
}
# seed_raw_calib NAME DIR: a raw calibration folder as one seed, its three files separated by "--" lines.
seed_raw_calib() {
  [[ -f $2/calib_cam_to_cam.txt ]] || return 0
  mkdir -p "$work/seeds/fuzz_kitti_calib"
  { cat "$2/calib_cam_to_cam.txt"; echo --; cat "$2/calib_velo_to_cam.txt"; echo --; cat "$2/calib_imu_to_velo.txt"; } \
    >"$work/seeds/fuzz_kitti_calib/raw-$1"
}
# seed_euroc NAME RAW_OXTS_DIR: a raw oxts folder as an EuRoC csv (time of day in ns, gyro, acc).
seed_euroc() {
  [[ -f $2/timestamps.txt ]] || return 0
  mkdir -p "$work/seeds/fuzz_euroc_imu"
  local out=$work/seeds/fuzz_euroc_imu/$1 k=0
  echo "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y,w_RS_S_z,a_RS_S_x [m s^-2],a_RS_S_y,a_RS_S_z" >"$out"
  while read -r _ clock && ((k < 200)); do
    printf -v file '%s/data/%010d.txt' "$2" "$k"
    awk -v clock="$clock" 'BEGIN { split(clock, c, ":") }
      { printf "%.0f,%s,%s,%s,%s,%s,%s\n", (c[1] * 3600 + c[2] * 60 + c[3]) * 1e9, $18, $19, $20, $12, $13, $14 }' \
      "$file" >>"$out"
    k=$((k + 1))
  done <"$2/timestamps.txt"
}

# seed_tum NAME KITTI_POSES: the first 100 poses of a KITTI pose file as a TUM file (t = k / 10 s; the
# quaternion from the trace, fine away from 180-degree rotations, which trajectories do not have).
seed_tum() {
  [[ -f $2 ]] || return 0
  mkdir -p "$work/seeds/fuzz_trajectory"
  head -n 100 "$2" | awk '{ w = sqrt(1 + $1 + $6 + $11) / 2
    printf "%.9f %s %s %s %.9f %.9f %.9f %.9f\n", (NR - 1) / 10, $4, $8, $12,
      ($10 - $7) / (4 * w), ($3 - $9) / (4 * w), ($5 - $2) / (4 * w), w }' >"$work/seeds/fuzz_trajectory/tum-$1"
}

# The configuration's seeds: the documented defaults, whole, and the same with values overridden.
seed fuzz_config "$root/config/default.yaml" 1000
mkdir -p "$work/seeds/fuzz_config"
printf 'estimator:\n  window_size: 7\n  gravity: [0, 0, -9.80665]\nobjects:\n  model: ctrv\n  priors: { car: { height: 1.6 } }\n' \
  >"$work/seeds/fuzz_config/overrides.yaml"

if [[ -x $sim_bin ]]; then
  # 30 frames with --bad-stretches 2: a duplicate and a backward time step in the 100 Hz records.
  "$sim_bin" --out "$work/sim" --frames 30 --bad-imu --bad-stretches 2 --quiet
  sim=$work/sim
  seed fuzz_oxts "$sim/oxts/0000.txt"
  for k in 0 1 2; do seed fuzz_oxts "$sim/raw/0000/oxts/data/000000000$k.txt"; done
  seed fuzz_kitti_timestamps "$sim/raw/0000/oxts/timestamps.txt"
  seed fuzz_kitti_timestamps "$sim/raw/0000/image_02/timestamps.txt"
  seed fuzz_kitti_calib "$sim/calib/0000.txt"
  seed fuzz_kitti_labels "$sim/label_02/0000.txt"
  # A results file: the labels with an 18th column, the score.
  mkdir -p "$work/seeds/fuzz_detections"
  # head first: with pipefail, sed killed by SIGPIPE when head stops reading would fail the run (exit 141).
  head -n 200 "$sim/label_02/0000.txt" | sed 's/$/ 0.9/' >"$work/seeds/fuzz_detections/sim-results"
  seed_euroc sim "$sim/raw/0000/oxts"
else
  echo "fuzz: WARNING: $sim_bin not found (build it with tools/build.sh); no dynavig-sim seeds" >&2
fi
if [[ -d $shared ]]; then
  kitti=$shared/kitti
  for f in "$kitti"/tracking/oxts/000[0-3].txt "$kitti/tracking/oxts-original-0000.txt"; do seed fuzz_oxts "$f" 100; done
  for k in 0 1; do seed fuzz_oxts "$kitti/raw/2011_09_26_drive_0001_sync/oxts/data/000000000$k.txt"; done
  for f in "$kitti"/tracking/timestamps/000[0-3].txt "$kitti/raw/2011_09_26_drive_0001_sync/oxts/timestamps.txt" \
    "$kitti/raw/2011_10_03_drive_0042/timestamps_extract.txt"; do seed fuzz_kitti_timestamps "$f"; done
  for f in "$kitti"/tracking/calib/000[0-3].txt "$kitti/tracking/calib-original-format/0000.txt"; do seed fuzz_kitti_calib "$f"; done
  seed_raw_calib 2011_09_26 "$kitti/raw/2011_09_26"
  seed fuzz_euroc_imu "$kitti/raw/2011_10_03_drive_0042/imu_100hz_euroc.csv"
  for f in "$kitti"/tracking/label_02/000[0-3].txt; do seed fuzz_kitti_labels "$f"; done
  for f in "$kitti"/tracking/detections/rrc/*/000[0-1].txt; do seed fuzz_kitti_labels "$f"; seed fuzz_detections "$f"; done
  for f in "$kitti"/tracking/peers/*/000[0-1].txt; do seed fuzz_trajectory "$f" 100; done
  seed_tum orbslam3-0000 "$kitti/tracking/peers/orbslam3-stereo/0000.txt"
  seed fuzz_bal "$shared/bal/dubrovnik-3-7-pre.txt" 1000
  seed fuzz_bal "$shared/bal/bal-ladybug-problem-49-7776-pre-shrink-1800.txt" 400
  seed fuzz_viw "$shared/windows/window10.viw" 100000
else
  echo "fuzz: WARNING: ../shared/data is absent; seeds from dynavig-sim only" >&2
fi

export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1}
failed=()
start=$(date +%s)
for bin in "$build_dir"/bin/fuzz_*; do
  name=$(basename "$bin")
  mkdir -p "$work/corpus/$name" "$work/seeds/$name"
  cat "$root/tests/fuzz/dict/common.dict" "$root/tests/fuzz/dict/$name.dict" >"$work/$name.dict" 2>/dev/null || true
  echo "fuzz: $name for ${seconds} s ($(ls "$work/seeds/$name" | wc -l) seeds)"
  # -timeout: one input taking 10 s is a hang; -rss_limit_mb / -malloc_limit_mb: a reader must not
  # allocate gigabytes for a short file. The log's last lines show the coverage reached.
  if ! "$bin" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -malloc_limit_mb=1024 -max_len=65536 \
      -dict="$work/$name.dict" -print_final_stats=1 -artifact_prefix="$work/artifacts/$name-" "$work/corpus/$name" "$work/seeds/$name" \
      >"$work/$name.log" 2>&1; then
    failed+=("$name")
    tail -n 60 "$work/$name.log" >&2
    echo "fuzz: $name FAILED; reproduce with: $bin $work/artifacts/$name-<crash file>" >&2
  else
    grep -E '^(Done|stat::number_of_executed_units|stat::peak_rss_mb)' "$work/$name.log" | tr '\n' ' '
    echo
  fi
done
echo "fuzz: $(ls "$build_dir"/bin/fuzz_* | wc -l) targets, $(( $(date +%s) - start )) s"
if ((${#failed[@]})); then
  echo "fuzz: FAILED: ${failed[*]}" >&2
  exit 1
fi
