"""Table I: every model x seeds (a Hydra multirun per model), mean and best-seed scores, PR curves."""

from __future__ import annotations

from pathlib import Path

from roar_lab.experiments.names import MODEL_NAMES, MODEL_ORDER, modality
from roar_lab.experiments.report import write_tables
from roar_lab.experiments.runs import ensure_runs, run_keys
from roar_lab.experiments.seed_tables import (best_runs, draws_file, group_from_runs,
                                              pr_curve_figure, seed_table)
from roar_lab.experiments.workspace import Workspace


def run(workspace: Workspace) -> list[Path]:
    records = ensure_runs(workspace, run_keys(MODEL_ORDER, ["none"], workspace.scale.seeds))
    groups = [(model, [r for r in records if r.key.model == model]) for model in MODEL_ORDER]
    table = seed_table("Table I: performance of the anomaly detection methods",
                       [group_from_runs([MODEL_NAMES[model], modality(model)], runs)
                        for model, runs in groups],
                       ["Model", "Modality"], workspace.scale.bootstrap_draws,
                       draws_file(workspace.root, "table1"))
    written = write_tables(workspace.root, "table1", [table], header=workspace.header("Table I"))
    written.append(draws_file(workspace.root, "table1"))
    named = [(MODEL_NAMES[model], runs) for model, runs in groups]
    written.append(pr_curve_figure("Table I: test PR curves (best seed)", best_runs(named),
                                   workspace.output("table1_pr_curves.png")))
    return written
