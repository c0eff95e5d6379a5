"""Conversion and labelling throughput (frames/s) on simulated logs.

    python experiments/benchmarks/bench_convert_label.py [--preset demo] [--workers 2]

Simulates the preset's logs once (not timed) as ROS 1 bags, as ROS 2 bags with compressed and with
raw images, and in the PAAD layout, then times `python -m data_tools.convert` for each and
`python -m roar_lab.label` on the episodes. Targets: at least 500 frames/s converting and 2,000
frames/s labelling on 2 cores; ROS 2 with compressed images at least 0.8 of the ROS 1 rate.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from data_tools.ros_types import SIMULATED_RAW_IMAGE_TOPIC
from roar_lab.data.episode import EpisodeReader, list_episodes

# name -> (simulator flags, converter flags) of each input kind
LOGS = {
    "rosbag1": (["--format", "rosbag1"], ["--format", "rosbag1"]),
    "rosbag2 compressed": (["--format", "rosbag2"], ["--format", "rosbag2"]),
    "rosbag2 raw": (["--format", "rosbag2", "--images", "raw"],
                    ["--format", "rosbag2", "--topics", f"image={SIMULATED_RAW_IMAGE_TOPIC}"]),
    "paad": (["--format", "paad"], ["--format", "paad"]),
}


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
        folders = {name: work / name.replace(" ", "_") for name in LOGS}
        for name, (simulate_flags, _) in LOGS.items():
            run("data_tools.simulate", "--preset", args.preset, "--seed", "0", "--quiet",
                *simulate_flags, "--out", str(folders[name]))
        rows = []
        for name, (_, convert_flags) in LOGS.items():
            out = work / f"episodes_{folders[name].name}"
            seconds = run("data_tools.convert", *convert_flags, "--workers", args.workers,
                          "--out", str(out), str(folders[name]))
            rows.append((f"convert {name}", frame_count(out), seconds))
        out = work / "episodes_rosbag1"
        seconds = run("roar_lab.label", "--workers", args.workers, str(out))
        rows.append(("label (in place)", frame_count(out), seconds))
    print(f"{'stage':<28}{'frames':>8}{'seconds':>10}{'frames/s':>10}")
    rates = {}
    for stage, frames, seconds in rows:
        rates[stage] = frames / seconds
        print(f"{stage:<28}{frames:>8}{seconds:>10.2f}{rates[stage]:>10.0f}")
    for kind in ("compressed", "raw"):
        print(f"rosbag2 {kind} / rosbag1: "
              f"{rates[f'convert rosbag2 {kind}'] / rates['convert rosbag1']:.2f}")


if __name__ == "__main__":
    main()
