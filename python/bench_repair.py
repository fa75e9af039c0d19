#!/usr/bin/env python3
"""Time of Pipeline.repair (one whole-clip call) against the C++ loop and posegraft-repair.

    PYTHONPATH=build/python python3 python/bench_repair.py [--build build] [--rounds 5] [--repeat 20] [INPUT ...]

For every input (default: the CMU clip 13_26 and the four Kinect v2 recordings of
examples/data) in the same run, on the same database (examples/data/cmu without the input, at
the input's rate): posegraft-python-reference's loop (Frame filled, Pipeline::process, outputs
stored: what the Python call does, in C++), posegraft-repair's own per-frame figure (process()
alone), and the Python call repair() measured around the call (argument checks, output arrays,
the loop). Rounds alternate C++ and Python, each `--repeat` runs, the pipeline reset between
runs; the minimum of each is reported, per frame, and the ratio Python / C++.
Not a test: figures go to docs/python.md with the machine and the command.
"""
import argparse
import os
import platform
import re
import subprocess
import time

import posegraft as pg

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(os.path.dirname(HERE), "examples", "data")


def parse_args():
    a = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    a.add_argument("--build", default="build", help="the build folder (its bin/ holds the C++ tools)")
    a.add_argument("--database", default=os.path.join(DATA, "cmu"))
    a.add_argument("--rounds", type=int, default=5)
    a.add_argument("--repeat", type=int, default=20)
    a.add_argument("inputs", nargs="*")
    args = a.parse_args()
    if not args.inputs:
        kinect = os.path.join(DATA, "kinect")
        args.inputs = [os.path.join(args.database, "13_26.bvh")] + sorted(
            os.path.join(kinect, f) for f in os.listdir(kinect) if f.endswith(".csv"))
    return args


def load(path, database):
    if path.endswith(".csv"):
        clip = pg.read_kinect2_csv(path)
    else:
        clip = pg.read_bvh(path)
    db = pg.Database.from_folders(database, clip.skeleton, frame_rate_hz=clip.frame_rate_hz, exclude=[path])
    return clip, db


def cpp_loop_s(args, path, kinect):
    tool = os.path.join(args.build, "bin", "posegraft-python-reference")
    cmd = [tool, "--database", args.database, "--input", path, "--repeat", str(args.repeat)] + (["--kinect"] if kinect else [])
    words = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout.split()
    return min(float(w) for w in words[words.index("loop_s") + 1:])


def repair_tool_us_per_frame(args, path, kinect, work):
    tool = os.path.join(args.build, "bin", "posegraft-repair")
    cmd = [tool, "--database", args.database, "--input", path, "--output", os.path.join(work, "bench.bvh")]
    if kinect:
        cmd += ["--input-format", "kinect2-csv"]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return float(re.search(r"([0-9.]+) us/frame", out).group(1))


def python_call_s(pipeline, clip, repeat):
    best = float("inf")
    for _ in range(repeat):
        pipeline.reset()
        t0 = time.perf_counter()
        pipeline.repair(clip.rotations, clip.states, times=clip.times, root_translation=clip.root_translation,
                        positions=clip.positions)
        best = min(best, time.perf_counter() - t0)
    return best


def main():
    args = parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}, posegraft {pg.__version__}")
    work = os.path.join(args.build, "bench-python")
    os.makedirs(work, exist_ok=True)
    ratios = []
    for path in args.inputs:
        kinect = path.endswith(".csv")
        clip, db = load(path, args.database)
        pipeline = pg.Pipeline(db)
        cpp, py = float("inf"), float("inf")
        for _ in range(args.rounds):
            cpp = min(cpp, cpp_loop_s(args, path, kinect))
            py = min(py, python_call_s(pipeline, clip, args.repeat))
        tool = repair_tool_us_per_frame(args, path, kinect, work)
        n = len(clip)
        ratios.append(py / cpp)
        print(f"{os.path.basename(path)}: {n} frames x {clip.skeleton.joint_count} joints, database {db.sample_count} "
              f"poses: C++ loop {1e6 * cpp / n:.2f} us/frame, posegraft-repair process() {tool:.1f} us/frame, "
              f"Python repair() {1e6 * py / n:.2f} us/frame; Python / C++ loop {py / cpp:.3f}")
    print(f"Python / C++ loop: max {max(ratios):.3f}, mean {sum(ratios) / len(ratios):.3f}")


if __name__ == "__main__":
    main()
