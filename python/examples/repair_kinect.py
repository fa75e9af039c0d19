#!/usr/bin/env python3
"""Repair a Kinect v2 recording with posegraft and plot its labels and error per joint over time.

    PYTHONPATH=build/python python3 python/examples/repair_kinect.py \\
        [--database examples/data/cmu] [--input examples/data/kinect/Ges01_wavehand.csv] \\
        [--faults] [--png repair.png] [--bvh repaired.bvh] [--cache db.pgdb]

The PNG has three panels over time: (1) the label of every joint (blue confident, red low,
yellow missing, as posegraft-demo draws them); (2) every joint's position error in mm;
(3) the error averaged over the joints, of the input and of the repaired output.

A real recording has no ground truth. Without --faults, the reference is the recording itself
(the tracker's reading as rotations), so the error is how far the repair moved each joint
away from it: where the tracker failed that is the point, elsewhere it should be nothing.
With --faults, two faults are put into a copy of the recording -- the right arm lost for
0.7 s (states missing, rotations meaningless) and the left elbow turned by a quarter turn
about its local y axis for 0.7 s while the tracker reports it tracked -- and the error is
measured against the recording as it was: the input's error on the faults and the repair's.

--cache: the database is loaded from this file when it exists, else built from --database
and saved there. A cache holds no motions to learn limits from: a loaded database runs with
the layout's literature limits, so its repair can differ a little from a folder build's.
"""
import argparse
import os
import sys

import numpy as np

import posegraft as pg

LABEL_COLOURS = ["#3465a4", "#cc0000", "#edd400"]  # confident, low, missing


def parse_args():
    a = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    a.add_argument("--database", default="examples/data/cmu", help="folder of CMU .bvh clips")
    a.add_argument("--input", default="examples/data/kinect/Ges01_wavehand.csv", help="Kinect v2 CSV recording")
    a.add_argument("--png", default="repair.png", help="the plot to write")
    a.add_argument("--bvh", help="also write the repaired motion as BVH")
    a.add_argument("--cache", help="database cache to load, or to write after building")
    a.add_argument("--faults", action="store_true", help="repair a copy with two synthetic faults; error vs the recording")
    return a.parse_args()


def load_database(args, skeleton, frame_rate_hz):
    if args.cache and os.path.exists(args.cache):
        db = pg.Database.load(args.cache)
        if db.skeleton.joint_names != skeleton.joint_names:
            sys.exit(f"repair_kinect: {args.cache} is a database of '{db.skeleton.name}', not of the recording's layout")
        return db
    db = pg.Database.from_folders(args.database, skeleton, frame_rate_hz=frame_rate_hz)
    for why in db.skipped:
        print(f"repair_kinect: warning: database file skipped: {why}", file=sys.stderr)
    if args.cache:
        db.save(args.cache)
    return db


def inject_faults(clip):
    """Rotations and states of the recording with two faults (see the module's docstring)."""
    names = clip.skeleton.joint_names
    rotations, states = clip.rotations.copy(), clip.states.copy()
    n, span = len(clip), int(round(0.7 * clip.frame_rate_hz))
    lost = [names.index(j) for j in ("ElbowRight", "WristRight", "HandRight", "HandTipRight", "ThumbRight")]
    a = n // 4
    states[a:a + span, lost] = int(pg.JointState.missing)
    rotations[a:a + span, lost] = [0.0, 0.0, 0.0, 1.0]
    b = (2 * n) // 3
    quarter = np.array([0.0, np.sin(np.pi / 4), 0.0, np.cos(np.pi / 4)], np.float32)  # about local y: (x, y, z, w)
    elbow = names.index("ElbowLeft")
    rotations[b:b + span, elbow] = quaternion_product(rotations[b:b + span, elbow], quarter)
    return rotations, states


def quaternion_product(p, q):
    """p * q for (..., 4) arrays of (x, y, z, w) quaternions."""
    px, py, pz, pw = np.moveaxis(p, -1, 0)
    qx, qy, qz, qw = np.moveaxis(q, -1, 0)
    return np.stack([pw * qx + px * qw + py * qz - pz * qy, pw * qy - px * qz + py * qw + pz * qx,
                     pw * qz + px * qy - py * qx + pz * qw, pw * qw - px * qx - py * qy - pz * qz], axis=-1)


def plot(path, clip, result, error_mm, reference, title):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    names = clip.skeleton.joint_names
    t = clip.times - clip.times[0]
    extent = [t[0], t[-1], len(names) - 0.5, -0.5]
    fig, axes = plt.subplots(3, 1, figsize=(12, 11), sharex=True, gridspec_kw={"height_ratios": [3, 3, 1.6]},
                             constrained_layout=True)

    axes[0].imshow(result.labels.T, aspect="auto", interpolation="nearest", extent=extent,
                   cmap=ListedColormap(LABEL_COLOURS), vmin=-0.5, vmax=2.5)
    axes[0].set_title("labels: " + ", ".join(f"{n} ({c})" for n, c in zip(pg.LABEL_NAMES, ["blue", "red", "yellow"])))

    image = axes[1].imshow(error_mm["repaired"].T, aspect="auto", interpolation="nearest", extent=extent,
                           cmap="viridis", vmin=0, vmax=max(50.0, float(np.percentile(error_mm["repaired"], 99.5))))
    colourbar = fig.colorbar(image, ax=axes, location="right", shrink=0.3, anchor=(0.0, 0.5), pad=0.01)
    colourbar.set_label("mm")
    axes[1].set_title(f"position error of the repaired joints against {reference}")
    for ax in axes[:2]:
        ax.set_yticks(range(len(names)))
        ax.set_yticklabels(names, fontsize=7)
    for key, colour in [("input", "#888a85"), ("repaired", "#4e9a06")]:
        axes[2].plot(t, error_mm[key].mean(axis=1), color=colour, label=key)
    axes[2].set_ylabel("mean over joints, mm")
    axes[2].set_xlabel("time, s")
    axes[2].legend(loc="upper right")
    fig.suptitle(title)
    fig.savefig(path, dpi=80)
    plt.close(fig)


def main():
    args = parse_args()
    clip = pg.read_kinect2_csv(args.input)
    db = load_database(args, clip.skeleton, clip.frame_rate_hz)
    model = pg.PipelineModel(db)
    pipeline = pg.Pipeline(model)
    if args.faults:
        rotations, states = inject_faults(clip)
        positions = None  # the measured positions would contradict the faults
        reference = "the recording without the faults"
    else:
        rotations, states, positions = clip.rotations, clip.states, clip.positions
        reference = "the recording (the repair's change)"
    result = pipeline.repair(rotations, states, times=clip.times, root_translation=clip.root_translation,
                             positions=positions)

    # forward kinematics with the recording's root translation: errors of the rotations alone
    truth = pg.forward_kinematics(clip.skeleton, clip.rotations, clip.root_translation)
    error_mm = {key: 1000.0 * np.linalg.norm(pg.forward_kinematics(clip.skeleton, r, clip.root_translation) - truth, axis=2)
                for key, r in [("input", rotations), ("repaired", result.rotations)]}

    counts = np.bincount(result.labels.ravel(), minlength=3)
    name = os.path.basename(args.input)
    plot(args.png, clip, result, error_mm, reference, f"{name} repaired by posegraft {pg.__version__} "
                                              f"(database of {db.sample_count} poses)")
    if args.bvh:
        pg.write_bvh(args.bvh, clip.skeleton, result.rotations, result.root_translation, clip.frame_rate_hz)
    print(f"repair_kinect: {name}: {len(clip)} frames, {clip.skeleton.joint_count} joints; joint-frames "
          + ", ".join(f"{n} {c}" for n, c in zip(pg.LABEL_NAMES, counts))
          + f"; replaced {int(result.replaced.sum())}; mean error input {error_mm['input'].mean():.1f} mm,"
          f" repaired {error_mm['repaired'].mean():.1f} mm; C++ loop {1e6 * result.loop_seconds / len(clip):.1f} us/frame;"
          f" wrote {args.png}")


if __name__ == "__main__":
    try:
        main()
    except pg.Error as e:
        sys.exit(f"repair_kinect: {e}")
