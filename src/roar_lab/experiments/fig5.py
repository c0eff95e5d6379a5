"""Fig. 5: synthetic prolonged total occlusion: PAAD vs ROAR against the number of occluded final
frames (k = 0 .. scale.synthetic.max_occluded) of clear test clips, each model's best seed."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from roar_lab.experiments.aggregate import best_record
from roar_lab.experiments.names import MODEL_NAMES, PAPER_THRESHOLD
from roar_lab.experiments.report import Table, save_figure, write_tables
from roar_lab.experiments.runs import ensure_runs, load_run_model, run_keys, split_episodes
from roar_lab.experiments.synthetic import occlude_clips, occlusion_sweep, select_clips
from roar_lab.experiments.workspace import Workspace
from roar_lab.viz.synthetic_occlusion import SyntheticOcclusion

MODELS = ("paad", "roar")


def run(workspace: Workspace) -> list[Path]:
    settings = workspace.scale.synthetic
    records = ensure_runs(workspace, run_keys(MODELS, ["none"], workspace.scale.seeds))
    best = {model: best_record([r for r in records if r.key.model == model]) for model in MODELS}
    clips = select_clips(split_episodes(best["roar"]), settings.clip_length, settings.clips,
                         before_failure=False)
    if not clips:
        raise ValueError(f"no clear clips of {settings.clip_length} frames in the test split")
    ks = list(range(min(settings.max_occluded, settings.clip_length) + 1))
    occluded = occlude_clips(clips, ks, SyntheticOcclusion(mode=settings.mode))
    probs = occlusion_sweep({model: load_run_model(best[model]) for model in MODELS}, occluded)
    scores = {model: value.max(axis=2) for model, value in probs.items()}  # (clips, ks)
    table = Table(f"Fig. 5: last-frame failure score of {len(clips)} clear test clips against the "
                  f"number k of totally occluded final frames ({settings.mode} images, LiDAR "
                  f"under 0.3 m)", ["k"] + [f"{MODEL_NAMES[m]} {column}" for m in MODELS
                                            for column in ("mean score", "alarm rate @ 0.5",
                                                           "alarm rate @ val threshold")])
    for k_index, k in enumerate(ks):
        row = [k]
        for model in MODELS:
            threshold = best[model].scores["val/best_threshold"]
            row += [float(scores[model][:, k_index].mean()),
                    float((scores[model][:, k_index] >= PAPER_THRESHOLD).mean()),
                    float((scores[model][:, k_index] >= threshold).mean())]
        table.add(*row)
    table.notes.append("Score = highest probability over the T steps of the horizon; each model's "
                       "best seed (" + ", ".join(f"{MODEL_NAMES[m]} seed {best[m].key.seed}, val "
                                                 f"threshold {best[m].scores['val/best_threshold']:.3f}"
                                                 for m in MODELS) + ").")
    written = write_tables(workspace.root, "fig5", [table], header=workspace.header("Fig. 5"))
    written.append(save_figure(fig5_figure(probs, scores, ks), workspace.output("fig5.png")))
    return written


def fig5_figure(probs: dict[str, np.ndarray], scores: dict[str, np.ndarray], ks: list[int]):
    figure, axes = plt.subplots(1, len(probs) + 1, figsize=(4.2 * (len(probs) + 1), 3.6))
    colours = plt.cm.viridis(np.linspace(0, 0.9, len(ks)))
    for axis, (model, values) in zip(axes, probs.items()):
        steps = np.arange(1, values.shape[2] + 1)
        for k_index, k in enumerate(ks):
            axis.plot(steps, values[:, k_index].mean(axis=0), color=colours[k_index], label=f"k={k}")
        axis.axhline(PAPER_THRESHOLD, color="red", linewidth=1)
        axis.set(title=f"{MODEL_NAMES[model]}: mean over clips", xlabel="steps ahead",
                 ylabel="failure probability", ylim=(0, 1))
    axes[0].legend(fontsize=7, ncol=2)
    summary = axes[-1]
    for model, values in scores.items():
        mean = values.mean(axis=0)
        spread = values.std(axis=0)
        summary.plot(ks, mean, marker="o", label=MODEL_NAMES[model])
        summary.fill_between(ks, mean - spread, mean + spread, alpha=0.2)
    summary.axhline(PAPER_THRESHOLD, color="red", linewidth=1)
    summary.set(title="last-frame score (mean ± sd)", xlabel="occluded final frames k",
                ylabel="max probability over horizon", ylim=(0, 1))
    summary.legend(fontsize=8)
    figure.tight_layout()
    return figure
