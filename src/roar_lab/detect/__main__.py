"""python -m roar_lab.detect EPISODES... --checkpoint CKPT --out OUT.mcap [--alarm-threshold 0.5 ...]

Replays episodes (files or folders) through a Detector built from a trained checkpoint or run
folder, writes `/ad/prob_of_failure` and `/ad/alarm` per frame next to copies of the inputs, and
prints the per-step latency (median, p95) and the alarm counts. The alarm filter, the staleness
bounds and the score's discount are flags (defaults: AlarmConfig, StalenessConfig, DetectorConfig);
the pre-processing always comes from the checkpoint's run. Exits 1 when the checkpoint cannot be
read or when the detector refused every step (no frame was scored).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from roar_lab.atomic import remove_stale_temporaries
from roar_lab.detect.detector import Detector, DetectorConfig, StalenessConfig
from roar_lab.detect.flags import add_flags, from_flags
from roar_lab.detect.replay import replay_episodes
from roar_lab.detect.scoring import AlarmConfig
from roar_lab.engine.checkpoint import CheckpointMismatchError, UnreadableCheckpointError


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m roar_lab.detect", allow_abbrev=False,
                                     description="Replay episodes through the streaming detector.")
    parser.add_argument("episodes", nargs="+", help="episode files or folders of episodes")
    parser.add_argument("--checkpoint", required=True, help="trained checkpoint (.ckpt) or run folder")
    parser.add_argument("--out", required=True, help="output MCAP file")
    add_flags(parser, AlarmConfig, "alarm", "alarm filter: at least MIN_ABOVE of the last WINDOW "
                                            "scores above THRESHOLD")
    add_flags(parser, StalenessConfig, "staleness", "late inputs: largest age (s) of an input's "
                                                    "latest value, and what happens past it")
    add_flags(parser, DetectorConfig, "detector", "score and robot")
    return parser


def detector_config(parser: argparse.ArgumentParser, args: argparse.Namespace) -> DetectorConfig:
    return from_flags(parser, args, DetectorConfig, "detector",
                      alarm=from_flags(parser, args, AlarmConfig, "alarm"),
                      staleness=from_flags(parser, args, StalenessConfig, "staleness"))


def main(argv: list[str] | None = None) -> int:
    parser = make_parser()
    args = parser.parse_args(argv)
    out = Path(args.out)
    for left in remove_stale_temporaries(out.parent, out.name):
        print(f"removed {left}, left by an interrupted run", file=sys.stderr)
    try:
        detector = Detector.from_checkpoint(args.checkpoint, detector_config(parser, args))
    except (UnreadableCheckpointError, CheckpointMismatchError, FileNotFoundError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    report = replay_episodes(detector, args.episodes, out)
    print(report.summary())
    if not report.frames:
        print(f"error: no episode frames in {', '.join(args.episodes)}", file=sys.stderr)
        return 1
    if not len(report.latencies_s):
        print(f"error: the detector refused every one of the {report.frames} steps "
              f"(see the input errors in {out})", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
