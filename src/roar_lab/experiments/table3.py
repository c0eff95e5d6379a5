"""Table III: the ablations of ROAR x seeds, mean and best-seed scores, PR curves."""

from __future__ import annotations

from pathlib import Path

from roar_lab.experiments.names import ABLATION_NAMES, ABLATION_ORDER
from roar_lab.experiments.report import save_draws, write_tables
from roar_lab.experiments.runs import ensure_runs, run_keys
from roar_lab.experiments.seed_tables import (best_runs, group_from_runs, pr_curve_figure,
                                              seed_table)
from roar_lab.experiments.workspace import Workspace


def run(workspace: Workspace) -> list[Path]:
    records = ensure_runs(workspace, run_keys(["roar"], ABLATION_ORDER, workspace.scale.seeds))
    groups = [(ablation, [r for r in records if r.key.ablation == ablation])
              for ablation in ABLATION_ORDER]
    table, draws = seed_table("Table III: ablation study",
                       [group_from_runs([ABLATION_NAMES[ablation]], runs)
                        for ablation, runs in groups],
                       ["Model"], workspace.scale.bootstrap_draws)
    written = write_tables(workspace.root, "table3", [table], header=workspace.header("Table III"))
    written.append(save_draws(workspace.root, "table3", draws))
    named = [(ABLATION_NAMES[ablation], runs) for ablation, runs in groups]
    written.append(pr_curve_figure("Table III: test PR curves (best seed)", best_runs(named),
                                   workspace.output("table3_pr_curves.png")))
    return written
