"""Table I: every model x seeds (a Hydra multirun per model), mean and best-seed scores with
intervals, PR curves; and the reference learner's rows (with and without history) on the same
episodes."""

from __future__ import annotations

from pathlib import Path

from roar_lab.experiments.names import MODEL_NAMES, MODEL_ORDER, modality
from roar_lab.experiments.reference_runs import (MEMORYLESS_NAME, NAME, NAMES,
                                                   ensure_reference_runs)
from roar_lab.experiments.report import save_draws, write_tables
from roar_lab.experiments.runs import ensure_runs, run_keys
from roar_lab.experiments.seed_tables import (best_runs, group_from_runs, pr_curve_figure,
                                              seed_table)
from roar_lab.experiments.workspace import Workspace


def run(workspace: Workspace) -> list[Path]:
    records = ensure_runs(workspace, run_keys(MODEL_ORDER, ["none"], workspace.scale.seeds))
    named = [(MODEL_NAMES[model], [r for r in records if r.key.model == model])
             for model in MODEL_ORDER]
    last_model_runs = [r for r in records if r.key.model == MODEL_ORDER[-1]]
    features = {}  # the episodes' hand-made features, shared by the two variants
    for variant, name in NAMES.items():
        named.append((name, ensure_reference_runs(workspace, last_model_runs, variant, features)))
    modalities = [modality(model) for model in MODEL_ORDER] + ["Multi-Modal"] * len(NAMES)
    table, draws = seed_table("Table I: performance of the anomaly detection methods",
                       [group_from_runs([name, kind], runs)
                        for (name, runs), kind in zip(named, modalities)],
                       ["Model", "Modality"], workspace.scale.bootstrap_draws)
    table.notes.append(f"{NAME}: gradient-boosted trees per horizon step on hand-made "
                       f"LiDAR, path and image features and their changes over the last 1 and 3 "
                       f"frames (roar_lab.eval.reference), fitted on the same training episodes "
                       f"per seed; a yardstick for what the data holds. {MEMORYLESS_NAME}: the "
                       f"same trees on the current frame's features only, the yardstick for a "
                       f"detector without memory (PAAD).")
    written = write_tables(workspace.root, "table1", [table], header=workspace.header("Table I"))
    written.append(save_draws(workspace.root, "table1", draws))
    written.append(pr_curve_figure("Table I: test PR curves (best seed)", best_runs(named),
                                   workspace.output("table1_pr_curves.png")))
    return written
