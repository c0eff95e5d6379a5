"""python -m roar_lab.demo [--out demo_out] : the whole chain on simulated data, on a CPU.

Simulates the `demo` preset as ROS 1 bags, converts and labels them, writes the shared camera trunk
(a seeded random one at half resolution unless `--pretrain-steps N` pretrains it on the
simulator's visual-navigation ground truth: the few steps that fit here explain nothing and a
random trunk scored no worse, see docs/training.md), fills the feature cache of that trunk,
trains ROAR and PAAD side by side (one core each, their output in `runs/MODEL.log`), fits the
reference learner (gradient-boosted trees on hand-made sensor features,
`roar_lab.eval.reference`) on the same training episodes, and prints their test PR-AUC and F1
side by side. Every stage is the project's own command, run as a user
would; a re-run skips what is finished.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from roar_lab.experiments.reference_runs import fit_reference_run
from roar_lab.experiments.runs import read_run
from roar_lab.experiments.workspace import (DataPaths, Stage, StageFailed, build_feature_cache,
                                            prepare_data, run_stages_at_once)
from roar_lab.logs import add_logging_flags, configure_from_args

MODELS = ("roar", "paad")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m roar_lab.demo", description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("demo_out"))
    parser.add_argument("--preset", default="demo")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--pretrain-steps", type=int, default=0,
                        help="visual-navigation pretraining steps of the camera trunk (default 0: "
                             "a seeded random trunk)")
    parser.add_argument("--experiment", default="demo", help="conf/experiment/ preset for training")
    add_logging_flags(parser)
    args = parser.parse_args(argv)
    configure_from_args(args)
    out = args.out.resolve()
    started = time.perf_counter()
    try:
        runs = prepare_and_train(out, args)
    except StageFailed as error:  # names the failed stage (each training with its log)
        print(f"error: {error}", file=sys.stderr)
        return 1
    scores = {model: json.loads((runs / model / "scores.json").read_text()) for model in MODELS}
    reference = runs / "reference_gbm"
    if not (reference / "scores.json").exists():
        fit_reference_run(read_run(runs / MODELS[0]), args.seed, reference, {})
    scores["GBM"] = json.loads((reference / "scores.json").read_text())
    print_table(scores, time.perf_counter() - started)
    return 0


def prepare_and_train(out: Path, args: argparse.Namespace) -> Path:
    """Data, trunk and feature cache, then ROAR and PAAD side by side; returns the runs folder."""
    episodes, trunk = out / "episodes", out / "trunk.pt"
    prepare_data(DataPaths(logs=out / "logs", episodes=episodes, trunk=trunk), args.preset,
                 args.seed, args.pretrain_steps)
    runs = out / "runs"
    pending = [model for model in MODELS if not (runs / model / "scores.json").exists()]
    if pending:
        overrides = [f"experiment={args.experiment}", f"seed={args.seed}", f"data.root={episodes}",
                     f"camera_trunk={trunk}"]
        build_feature_cache(overrides, [args.seed])
        run_stages_at_once([Stage(f"train {model}", ("roar_lab.train", f"model={model}",
                                                    *overrides, f"hydra.run.dir={runs / model}"),
                                  runs / f"{model}.log") for model in pending])
    return runs


def print_table(scores: dict[str, dict], seconds: float) -> None:
    positive_rate = next(iter(scores.values())).get("test/positive_rate", float("nan"))
    print(f"\ntest split (chance PR-AUC = positive rate = {positive_rate:.3f}); {seconds / 60:.1f} min")
    print(f"{'model':<8}{'PR-AUC':>8}{'F1@0.5':>8}{'F1@val thr':>12}")
    for model, values in scores.items():
        print(f"{model:<8}{values['test/pr_auc']:>8.3f}{values['test/f1']:>8.3f}"
              f"{values.get('test/f1_at_val_threshold', float('nan')):>12.3f}")


if __name__ == "__main__":
    sys.exit(main())
