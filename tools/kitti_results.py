#!/usr/bin/env python3
"""Writes docs/RESULTS.md from the outputs of tools/kitti_replicas.sh (standard library only).

    kitti_results.py OUT_DIR RESULTS.md GNSS_SIGMA [SWEEP_SIGMA ...]

OUT_DIR holds labels/SSSS/metrics.json, rrc/SSSS/metrics.json (dynavig-replay at GNSS_SIGMA),
orbslam3/SSSS.json (dynavig-eval on the ORB-SLAM3 stereo trajectory) and, for each SWEEP_SIGMA,
gnss/SWEEP_SIGMA/SSSS/metrics.json (dynavig-replay with the label boxes at that GNSS sigma)."""
import datetime
import json
import os
import statistics
import subprocess
import sys

# The paper's table (Jin et al., KITTI tracking, means over its sequences and objects).
PAPER_CAMERA = {"ate": 0.066, "rpe_t": 0.028, "rpe_r": 0.048}
PAPER_OBJECT = {"ate": 0.170, "rpe_t": 0.350, "rpe_r": 0.352, "scale": 17.26}
PAPER_OBJECTS = [("0003", 1), ("0005", 31), ("0011", 0), ("0011", 35), ("0018", 2), ("0018", 3)]


def load(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def fmt(x, digits=3):
    return "-" if x is None else f"{x:.{digits}f}"


def metric(x):
    """A metrics.json value, None when the replay could not compute it (null, or -1: nothing estimated)."""
    return None if x is None or x < 0 else x


def mean(values):
    values = [v for v in values if v is not None]
    return statistics.fmean(values) if values else None


def camera_metrics(m):
    """[ATE, RPE_t, RPE_R] of a replay's camera, None where it has none."""
    c = m["camera"] if m else {}
    return [metric(c.get(k)) for k in ("ate_rmse_m", "rpe_t_m_per_frame", "rpe_r_deg_per_frame")]


def heading_assumed(m):
    """Did the ego never drive off (a standing start: every estimated frame with the heading assumed)?"""
    return bool(m) and m.get("estimated_frames", 0) > 0 and m.get("heading_assumed_frames", 0) == m["estimated_frames"]


ASSUMED_NOTE = ("†: the ego never drove off, so its heading was never observed: the estimator started standing with "
                "the heading assumed (docs/replay.md, section \"Standing start\"). The camera's SE(3)-aligned figures do "
                "not see the heading, the objects' ATE in N does (metres at their ranges); such sequences are left out "
                "of the means.\n")


def tracked_object(m, track):
    """A replay's metrics of the object matched to label track `track`, None if not tracked (or no replay)."""
    return next((x for x in m["objects"].values() if x.get("label_track") == track), None) if m else None


def paper_object_metrics(m, track):
    """[ATE, RPE_t, RPE_R, scale error %] of the object matched to label track `track`, None if not tracked."""
    ob = tracked_object(m, track)
    if ob is None:
        return None
    return [ob.get("ate_rmse_m"), ob.get("rpe_t_m_per_m"), ob.get("rpe_r_deg_per_m"),
            None if ob.get("scale_error") is None else 100 * ob["scale_error"]]


def aligned_object_table(runs):
    """The paper's objects' ATE without alignment and with each track aligned on its own (SE(3), Sim(3))."""
    keys = ("ate_rmse_m", "ate_se3_aligned_rmse_m", "ate_sim3_aligned_rmse_m")
    L = ["## The paper's objects' ATE with each track aligned\n",
         "The paper does not say whether its object ATE aligns the tracks. Under the prior height model an object's "
         "depth is proportional to its scale (d = s h / box height), so a scale error costs its fraction of the "
         "range along the line of sight, metres at these objects' ranges. The same tracks as above, aligned each "
         "on its own onto its ground truth as `evo_ape --align` (SE(3)) and `--align --correct_scale` (Sim(3)) do; "
         "an alignment also absorbs part of the errors that vary along the track. \"-\": not tracked, or collinear "
         "positions (the alignment is undetermined).\n",
         "| object | labels ATE (m), none | SE(3) | Sim(3) | rrc ATE (m), none | SE(3) | Sim(3) |",
         "|---|---|---|---|---|---|---|"]
    cols = {(det, k): [] for det in ("labels", "rrc") for k in keys}
    for seq, track in PAPER_OBJECTS:
        row = [f"{seq[2:]}-{track}"]
        for det in ("labels", "rrc"):
            ob = tracked_object(runs[det].get(seq), track)
            for k in keys:
                v = metric(ob.get(k)) if ob else None
                cols[(det, k)].append(v)
                row.append(fmt(v))
        L.append("| " + " | ".join(row) + " |")
    # Per detection source, the means over the objects that have all three values, so that they compare.
    means = []
    for det in ("labels", "rrc"):
        full = [i for i in range(len(PAPER_OBJECTS)) if all(cols[(det, k)][i] is not None for k in keys)]
        means += [fmt(mean([cols[(det, k)][i] for i in full])) for k in keys]
    L.append("| **mean** (objects with all three) | " + " | ".join(means) + " |")
    L.append(f"| paper (real images, alignment not stated) | {PAPER_OBJECT['ate']:.3f} | | | | | |\n")
    return L


def main():
    out, results, sigma, sweep = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4:]
    seqs = sorted(s for s in os.listdir(os.path.join(out, "labels")) if os.path.isfile(os.path.join(out, "labels", s, "metrics.json")))
    runs = {det: {s: load(os.path.join(out, det, s, "metrics.json")) for s in seqs} for det in ("labels", "rrc")}
    peer = {s: load(os.path.join(out, "orbslam3", s + ".json")) for s in seqs}
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    try:
        commit = subprocess.run(["git", "-C", root, "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    except OSError:
        commit = "unknown"
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")

    L = []
    L.append("# DynaVIG on KITTI replicas, beside the paper and ORB-SLAM3\n")
    L.append(f"Generated {now} at commit {commit} by `tools/kitti_replicas.sh` (this file is its output; rerun it to refresh).\n")
    L.append("**The images are rendered.** Each sequence is a replica written by `dynavig-sim --from-kitti`: the real "
             "KITTI trajectory (oxts), frame times, calibration and object tracks (label_02), with images rendered by "
             "the project's simulator and a 100 Hz IMU synthesised from the trajectory (tactical-grade noise, "
             "docs/sim.md); KITTI's image sequences are not available here. So the camera and object figures measure "
             "the estimator on real motion and real object tracks, not on real imagery: they are not a like-for-like "
             "comparison with the paper, which ran on KITTI's images. ORB-SLAM3 stereo ran on the real images "
             "(`peers/orbslam3-stereo`), evaluated here with `dynavig-eval` in the same way.\n")
    L.append(f"GNSS is simulated from the ground truth at 1 Hz, sigma {sigma} m horizontal, {2 * float(sigma):g} m vertical "
             "(the paper also simulates GNSS from the ground truth). Camera: ATE after SE(3) alignment, RPE per frame "
             "(delta 1 frame), as `dynavig-eval --align se3 --delta 1 --unit frame`. Objects: centre track in N, ATE "
             "(no alignment), RPE per metre, scale error: the mean of |s - s_true| / s_true over the track's estimates. Detections: "
             "`labels` uses label_02's boxes; `rrc` the real RRC detector's boxes (Car, Pedestrian), with its misses "
             "and false positives; object identities are the label tracks matched by box overlap (IoU >= 0.5).\n")

    L.append("What these figures show and what is known to be wrong with them: docs/replay.md, section \"KITTI replicas\".\n")
    L.append("## Camera\n")
    L.append("| sequence | frames | labels ATE (m) | RPE_t (m/f) | RPE_R (deg/f) | rrc ATE (m) | RPE_t (m/f) | RPE_R (deg/f) | ORB-SLAM3 stereo ATE (m) | RPE_t (m/f) | RPE_R (deg/f) |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|")
    cols = {k: [] for k in ("la", "lt", "lr", "ra", "rt", "rr", "pa", "pt", "pr")}
    for s in seqs:
        lab, rrc, p = runs["labels"][s], runs["rrc"][s], peer[s]
        row = [s + (" †" if heading_assumed(lab) else ""), str(lab["frames"])]
        for key, m in (("l", lab), ("r", rrc)):
            vals = camera_metrics(m)
            for suffix, v in zip("atr", vals):
                cols[key + suffix].append(v)
            row += [fmt(vals[0]), fmt(vals[1], 4), fmt(vals[2], 4)]
        vals = [p["ate"]["rmse"], p["rpe"]["trans_rmse"], p["rpe"]["rot_rmse_deg"]] if p else [None] * 3
        for suffix, v in zip("atr", vals):
            cols["p" + suffix].append(v)
        row += [fmt(vals[0]), fmt(vals[1], 4), fmt(vals[2], 4)]
        L.append("| " + " | ".join(row) + " |")
    # Means over the sequences DynaVIG estimated with an observed heading, so that every column averages the same ones.
    both = [i for i, v in enumerate(cols["la"]) if v is not None and not heading_assumed(runs["labels"][seqs[i]])]
    L.append(f"| **mean** ({len(both)} sequences) | | " + " | ".join(
        fmt(mean([cols[k][i] for i in both]), 3 if k[1] == "a" else 4) for k in ("la", "lt", "lr", "ra", "rt", "rr", "pa", "pt", "pr")) + " |")
    L.append(f"| paper (DynaVIG, real images) | | {PAPER_CAMERA['ate']:.3f} | {PAPER_CAMERA['rpe_t']:.4f} | {PAPER_CAMERA['rpe_r']:.4f} | | | | | | |\n")
    if any(heading_assumed(runs["labels"][s]) for s in seqs):
        L.append(ASSUMED_NOTE)

    L.append("## The paper's objects\n")
    L.append("| object | labels ATE (m) | RPE_t (m/m) | RPE_R (deg/m) | scale error (%) | rrc ATE (m) | RPE_t (m/m) | RPE_R (deg/m) | scale error (%) |")
    L.append("|---|---|---|---|---|---|---|---|---|")
    ocols = {k: [] for k in ("la", "lt", "lr", "ls", "ra", "rt", "rr", "rs")}
    for seq, track in PAPER_OBJECTS:
        row = [f"{seq[2:]}-{track}"]
        for key in ("labels", "rrc"):
            m = runs[key].get(seq)
            found = paper_object_metrics(m, track)
            vals = found or [None] * 4
            for suffix, v in zip("atrs", vals):
                ocols[key[0] + suffix].append(v)
            row += [fmt(vals[0]), fmt(vals[1]), fmt(vals[2]), fmt(vals[3], 2)]
            if m is None:
                row[-4:] = ["(not run)"] + ["-"] * 3
            elif found is None:
                row[-4:] = ["(not tracked)"] + ["-"] * 3
        L.append("| " + " | ".join(row) + " |")
    L.append("| **mean** | " + " | ".join(
        fmt(mean(ocols[k]), 2 if k[1] == "s" else 3) for k in ("la", "lt", "lr", "ls", "ra", "rt", "rr", "rs")) + " |")
    L.append(f"| paper (real images) | {PAPER_OBJECT['ate']:.3f} | {PAPER_OBJECT['rpe_t']:.3f} | {PAPER_OBJECT['rpe_r']:.3f} | {PAPER_OBJECT['scale']:.2f} | | | | |\n")
    L += aligned_object_table(runs)

    if sweep:
        L += gnss_sweep_table(out, seqs, sigma, runs["labels"], sweep)
    L.append("## All tracked objects (labels detections)\n")
    L.append("Medians over every object with metrics; RPE needs a path of at least a few metres.\n")
    L.append("| sequence | objects | median ATE (m) | median RPE_t (m/m) | median RPE_R (deg/m) | median scale error (%) |")
    L.append("|---|---|---|---|---|---|")
    for s in seqs:
        obs = list(runs["labels"][s]["objects"].values())
        def med(key, factor=1.0):
            v = [o[key] * factor for o in obs if o.get(key) is not None]
            return statistics.median(v) if v else None
        L.append(f"| {s}{' †' if heading_assumed(runs['labels'][s]) else ''} | {len(obs)} | {fmt(med('ate_rmse_m'))} | {fmt(med('rpe_t_m_per_m'))} | {fmt(med('rpe_r_deg_per_m'))} | {fmt(med('scale_error', 100), 2)} |")
    L.append("")

    L.append("## Speed and health (labels detections)\n")
    L.append("| sequence | real-time factor | front-end ms/frame | back-end ms/keyframe | skipped frames | failed solves | warnings |")
    L.append("|---|---|---|---|---|---|---|")
    for s in seqs:
        m = runs["labels"][s]
        L.append(f"| {s} | {m['real_time_factor']:.1f} | {m['timing_ms']['frontend']:.1f} | {m['timing_ms']['backend_keyframe']:.1f} | "
                 f"{len(m['skipped_frames'])} | {m['estimator']['failed_solves']} | {len(m['warnings'])} |")
    for s in seqs:
        m = runs["labels"][s]
        if m["skipped_frames"]:
            reasons = sorted({x["reason"] for x in m["skipped_frames"]})
            L.append(f"\n{s}: {len(m['skipped_frames'])} of {m['frames']} frames skipped: " + "; ".join(reasons) + ".")
    L.append("\nTimes are wall clock on the machine that ran the script, with whatever else it was running; see "
             "bench/RESULTS.md for benchmarks.\n")
    with open(results, "w") as f:
        f.write("\n".join(L))
    print(f"kitti_results: wrote {results} ({len(seqs)} sequences)", file=sys.stderr)


def gnss_sweep_table(out, seqs, sigma, main_runs, sweep):
    """The camera's and the paper's objects' means against the GNSS sigma (label boxes)."""
    by_sigma = {float(sigma): main_runs}
    for g in sweep:
        by_sigma[float(g)] = {s: load(os.path.join(out, "gnss", g, s, "metrics.json")) for s in seqs}
    # Means over the sequences estimated at every sigma, so that the rows average the same sequences.
    common = [s for s in seqs if all(camera_metrics(r.get(s))[0] is not None and not heading_assumed(r.get(s)) for r in by_sigma.values())]
    L = ["## Against the GNSS noise (labels detections)\n",
         "The same replicas replayed with the label boxes at other GNSS sigmas (horizontal; vertical twice that), "
         "GNSS seed 1. DESIGN.md records the paper's GNSS as simulated from the ground truth with Gaussian noise at "
         f"1 Hz, not its sigma. Camera means over the {len(common)} sequences estimated at every sigma; what the rows "
         "show: docs/replay.md, section \"KITTI replicas\".\n",
         "| GNSS sigma (m) | camera ATE (m) | RPE_t (m/f) | RPE_R (deg/f) | paper objects ATE (m) | RPE_t (m/m) | RPE_R (deg/m) | scale error (%) | objects tracked |",
         "|---|---|---|---|---|---|---|---|---|"]
    for g in sorted(by_sigma):
        runs = by_sigma[g]
        cam = [mean([camera_metrics(runs[s])[i] for s in common]) for i in range(3)]
        obs = [v for v in (paper_object_metrics(runs.get(seq), track) for seq, track in PAPER_OBJECTS) if v]
        ob = [mean([v[i] for v in obs]) for i in range(4)]
        L.append(f"| {g:g} | {fmt(cam[0])} | {fmt(cam[1], 4)} | {fmt(cam[2], 4)} | {fmt(ob[0])} | {fmt(ob[1])} | "
                 f"{fmt(ob[2])} | {fmt(ob[3], 2)} | {len(obs)} of {len(PAPER_OBJECTS)} |")
    L.append(f"| paper (real images) | {PAPER_CAMERA['ate']:.3f} | {PAPER_CAMERA['rpe_t']:.4f} | {PAPER_CAMERA['rpe_r']:.4f} | "
             f"{PAPER_OBJECT['ate']:.3f} | {PAPER_OBJECT['rpe_t']:.3f} | {PAPER_OBJECT['rpe_r']:.3f} | {PAPER_OBJECT['scale']:.2f} | |\n")
    return L


if __name__ == "__main__":
    main()
