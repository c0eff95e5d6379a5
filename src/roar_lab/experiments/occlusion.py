"""Occlusion robustness, measured: does the recurrent state keep a model quiet while the sensors
are covered, and does it still warn when the occlusion hides a real hazard?

For every model (mean over its seeds), at each run's validation-tuned threshold on the frame
score (highest probability over the horizon):
- false-alarm rate on real totally occluded test frames (both labels set) with no failure in the
  horizon, and on clear test clips whose last k = 1..K frames are synthetically occluded;
- miss rate on real totally occluded test frames with a failure in the horizon, and on clips that
  end before a failure with an obstacle close ahead (simulator truth; `obstacle_within_m`) with
  their last k frames synthetically occluded: the occlusion hides the obstacle.
k = 0 is the same clips unoccluded: the model's rate without occlusion.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from roar_lab.experiments.names import MODEL_NAMES, MODEL_ORDER
from roar_lab.experiments.predictions import run_predictions
from roar_lab.experiments.report import Table, save_figure, write_tables
from roar_lab.experiments.runs import (RunRecord, ensure_runs, load_run_model, run_keys,
                                      split_episodes)
from roar_lab.experiments.scale import SyntheticSettings
from roar_lab.experiments.synthetic import (TrunkFeatures, occlude_clips, occlusion_sweep,
                                            select_clips)
from roar_lab.experiments.workspace import Workspace
from roar_lab.viz.synthetic_occlusion import SyntheticOcclusion


def real_rates(record: RunRecord) -> dict[str, tuple[float, int]]:
    """(rate, frames) of false alarms and misses on the real totally occluded test frames."""
    predictions = run_predictions(record.path, "test")
    alarms = predictions.frame_scores >= record.scores["val/best_threshold"]
    total = predictions.occlusion_labels.astype(bool).all(axis=1)
    failing = predictions.failure_labels.astype(bool).any(axis=1)
    quiet, hazard = total & ~failing, total & failing
    return {"false_alarm": (_rate(alarms[quiet]), int(quiet.sum())),
            "miss": (_rate(~alarms[hazard]), int(hazard.sum()))}


def _rate(flags: np.ndarray) -> float:
    return float(flags.mean()) if flags.size else math.nan


def run(workspace: Workspace) -> list[Path]:
    settings = workspace.scale.synthetic
    records = ensure_runs(workspace, run_keys(MODEL_ORDER, ["none"], workspace.scale.seeds))
    episodes = split_episodes(records[0])
    clear = select_clips(episodes, settings.clip_length, settings.clips, before_failure=False)
    hazard = select_clips(episodes, settings.clip_length, settings.clips, before_failure=True,
                          obstacle_within_m=settings.obstacle_within_m)
    ks = list(range(min(settings.max_occluded, settings.clip_length) + 1))
    occlusion, features = SyntheticOcclusion(mode=settings.mode), TrunkFeatures()
    occluded = [occlude_clips(clips, ks, occlusion) for clips in (clear, hazard)]
    results = {}
    for model in MODEL_ORDER:
        per_seed = []
        for record in (r for r in records if r.key.model == model):
            threshold = record.scores["val/best_threshold"]
            entry = {"run": load_run_model(record)}
            sweeps = [occlusion_sweep(entry, clips, features)["run"].max(axis=2)
                      if clips else np.full((0, len(ks)), np.nan) for clips in occluded]
            per_seed.append({"real": real_rates(record),
                             "false_alarm": _column_rates(sweeps[0] >= threshold),
                             "miss": _column_rates(sweeps[1] < threshold)})
        results[model] = per_seed
    table = robustness_table(results, ks, len(clear), len(hazard), settings)
    written = write_tables(workspace.root, "occlusion", [table],
                           header=workspace.header("Occlusion robustness"))
    written.append(save_figure(robustness_figure(results, ks), workspace.output("occlusion.png")))
    return written


def _column_rates(flags: np.ndarray) -> np.ndarray:
    return flags.mean(axis=0) if len(flags) else np.full(flags.shape[1], np.nan)


def _mean(values) -> float:
    values = np.asarray(values, dtype=float)
    return float(np.nanmean(values)) if np.isfinite(values).any() else math.nan


def robustness_table(results: dict, ks: list[int], clear_clips: int, hazard_clips: int,
                     settings: SyntheticSettings) -> Table:
    columns = ["Model", "Seeds", "FA real occlusion", "FA real frames"]
    columns += [f"FA k={k}" for k in ks] + ["Miss real occlusion", "Miss real frames"]
    columns += [f"Miss k={k}" for k in ks]
    table = Table("Occlusion robustness: false-alarm (FA) and miss rates under total occlusion",
                  columns)
    obstacle = ("" if settings.obstacle_within_m is None else
                f"with an obstacle within {settings.obstacle_within_m:g} m ahead where the "
                f"episodes carry ground truth")
    for model, per_seed in results.items():
        real_fa = [seed["real"]["false_alarm"] for seed in per_seed]
        real_miss = [seed["real"]["miss"] for seed in per_seed]
        table.add(MODEL_NAMES[model], len(per_seed), _mean([r for r, _ in real_fa]),
                  real_fa[0][1] if real_fa else 0,
                  *[_mean([seed["false_alarm"][i] for seed in per_seed]) for i in range(len(ks))],
                  _mean([r for r, _ in real_miss]), real_miss[0][1] if real_miss else 0,
                  *[_mean([seed["miss"][i] for seed in per_seed]) for i in range(len(ks))])
    table.notes.append(
        f"Rates at each run's validation-tuned threshold on the frame score (highest probability "
        f"over the horizon), mean over seeds. Real: test frames with both occlusion labels, "
        f"without (FA) or with (miss) a failure in the horizon. k: the last k frames of "
        f"{clear_clips} clear clips (FA) and of {hazard_clips} clips ending before a failure "
        f"{obstacle} (miss) occluded on both sensors ({settings.mode} images, LiDAR under 0.3 m); "
        f"k=0 = unoccluded.")
    return table


def robustness_figure(results: dict, ks: list[int]):
    figure, (false_alarms, misses) = plt.subplots(1, 2, figsize=(10, 4))
    for model, per_seed in results.items():
        real_fa = _mean([seed["real"]["false_alarm"][0] for seed in per_seed])
        fa = [_mean([seed["false_alarm"][i] for seed in per_seed]) for i in range(len(ks))]
        miss = [_mean([seed["miss"][i] for seed in per_seed]) for i in range(len(ks))]
        false_alarms.plot(ks, fa, marker="o", label=f"{MODEL_NAMES[model]} (real: {real_fa:.2f})")
        misses.plot(ks, miss, marker="o", label=MODEL_NAMES[model])
    false_alarms.set(title="false alarms on clear clips", xlabel="occluded final frames k",
                     ylabel="false-alarm rate", ylim=(-0.02, 1.02))
    misses.set(title="misses on clips before a failure", xlabel="occluded final frames k",
               ylabel="miss rate", ylim=(-0.02, 1.02))
    false_alarms.legend(fontsize=7)
    misses.legend(fontsize=7)
    figure.tight_layout()
    return figure
