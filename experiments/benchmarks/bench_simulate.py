"""Simulator throughput, end to end (world, physics, rendering, JPEG, writing), in frames/s.

    python experiments/benchmarks/bench_simulate.py [--preset paper] [--format paad] [--jobs 2]

Target: the paper preset in at most 5 minutes on 2 cores, at least ~120 frames/s.
Frames are the autonomous frames written (the samples); a bag also holds the manual steps, which
are rendered too. CPU seconds per frame are printed as well: unlike wall time they do not change
when other work shares the machine.
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path

from data_tools.simulate import generate

TARGET_SECONDS, TARGET_FPS = 300.0, 120.0


def cpu_seconds() -> float:
    own, children = (resource.getrusage(who) for who in
                     (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="paper")
    parser.add_argument("--format", choices=("rosbag1", "paad"), default="paad")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        cpu_start, wall_start = cpu_seconds(), time.perf_counter()
        manifest = generate(args.preset, args.seed, args.format, Path(tmp) / "out",
                            jobs=args.jobs, progress=True)
        wall = time.perf_counter() - wall_start
        cpu = cpu_seconds() - cpu_start
    frames = sum(unit["frames"] for unit in manifest["units"].values())
    steps = sum(unit.get("steps", unit["frames"]) for unit in manifest["units"].values())
    fps = frames / wall
    print(f"preset {args.preset}, format {args.format}, {args.jobs} processes "
          f"({os.cpu_count()} CPUs)")
    print(f"frames {frames} (logged steps {steps}) in {wall:.1f} s wall = {fps:.0f} frames/s; "
          f"{1000 * cpu / frames:.1f} CPU ms per frame")
    if args.preset == "paper":
        verdict = "meets" if wall <= TARGET_SECONDS and fps >= TARGET_FPS else "misses"
        print(f"{verdict} the target: <= {TARGET_SECONDS:.0f} s and >= {TARGET_FPS:.0f} frames/s")


if __name__ == "__main__":
    main()
