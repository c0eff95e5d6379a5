"""python -m roar_lab.detect EPISODES... --checkpoint CKPT --out OUT.mcap

Replays episodes (files or folders) through a Detector built from a trained checkpoint, writes
`/ad/prob_of_failure` and `/ad/alarm` per frame next to copies of the inputs, and prints the
per-step latency (median, p95) and the alarm counts.
"""

from __future__ import annotations

import argparse

from roar_lab.detect.detector import Detector
from roar_lab.detect.replay import replay_episodes


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m roar_lab.detect",
                                     description="Replay episodes through the streaming detector.")
    parser.add_argument("episodes", nargs="+", help="episode files or folders of episodes")
    parser.add_argument("--checkpoint", required=True, help="trained model checkpoint")
    parser.add_argument("--out", required=True, help="output MCAP file")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    detector = Detector.from_checkpoint(args.checkpoint)
    report = replay_episodes(detector, args.episodes, args.out)
    print(report.summary())


if __name__ == "__main__":
    main()
