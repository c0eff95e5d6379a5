"""Conversion and labelling throughput (frames/s) on simulated logs.

    python experiments/benchmarks/bench_convert_label.py [--preset demo] [--workers 2]

Simulates the preset's ROS 1 bags and PAAD-layout folder once (not timed), then times
`python -m data_tools.convert` for both formats and `python -m roar_lab.label` on the episodes.
Targets: at least 500 frames/s converting and 2,000 frames/s labelling on 2 cores.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from roar_lab.data.episode import EpisodeReader, list_episodes


def run(*args: str) -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", *args], check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def frame_count(folder: Path) -> int:
    return sum(len(EpisodeReader(path)) for path in list_episodes(folder))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--preset", default="demo")
    parser.add_argument("--workers", default="2")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for log_format in ("rosbag1", "paad"):
            run("data_tools.simulate", "--preset", args.preset, "--seed", "0", "--format",
                log_format, "--out", str(work / log_format))
        rows = []
        for log_format in ("rosbag1", "paad"):
            out = work / f"episodes_{log_format}"
            seconds = run("data_tools.convert", "--format", log_format, "--workers", args.workers,
                          "--out", str(out), str(work / log_format))
            frames = frame_count(out)
            rows.append((f"convert {log_format}", frames, seconds))
        out = work / "episodes_rosbag1"
        seconds = run("roar_lab.label", "--workers", args.workers, str(out))
        rows.append(("label (in place)", frame_count(out), seconds))
    print(f"{'stage':<20}{'frames':>8}{'seconds':>10}{'frames/s':>10}")
    for stage, frames, seconds in rows:
        print(f"{stage:<20}{frames:>8}{seconds:>10.2f}{frames / seconds:>10.0f}")


if __name__ == "__main__":
    main()
