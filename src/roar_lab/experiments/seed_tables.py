"""Tables I and III: groups of runs over seeds in the paper's layout, plus PR curves.

Columns: the paper's (mean and best-seed PR-AUC and F1 at 0.5), then the spread over seeds and
the F1 at the threshold tuned on the validation split (the paper notes F1 depends on it).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt

from roar_lab.eval.metrics import precision_recall_curve
from roar_lab.experiments.aggregate import best_record, summarise
from roar_lab.experiments.predictions import run_predictions
from roar_lab.experiments.report import Table, save_figure
from roar_lab.experiments.runs import RunRecord

METRICS = ("test/pr_auc", "test/f1", "test/f1_at_val_threshold", "test/positive_rate")
SUMMARY_COLUMNS = ["Average PR-AUC", "Average F1", "Best PR-AUC", "Best F1", "PR-AUC std",
                   "Average F1 @ val threshold", "Seeds", "Best seed"]


def seed_table(title: str, groups: list[tuple[list, list[RunRecord]]], label_columns: list[str]
               ) -> Table:
    """One row per group: its labels (e.g. model and modality), then the seed summary."""
    table = Table(title, label_columns + SUMMARY_COLUMNS)
    positive_rates = []
    for labels, records in groups:
        summary = summarise(records, METRICS)
        positive_rates.append(summary.mean["test/positive_rate"])
        table.add(*labels, summary.mean["test/pr_auc"], summary.mean["test/f1"],
                  summary.best["test/pr_auc"], summary.best["test/f1"], summary.std["test/pr_auc"],
                  summary.mean["test/f1_at_val_threshold"], summary.runs, summary.best_seed)
    if positive_rates:
        table.notes.append(f"Test split; chance PR-AUC (positive (frame, step) rate) = "
                           f"{max(positive_rates):.3f}. F1 at 0.5 unless stated; best = the seed "
                           f"with the highest test PR-AUC (paper).")
    return table


def best_runs(groups: list[tuple[str, list[RunRecord]]]) -> list[tuple[str, RunRecord]]:
    return [(name, best_record(records)) for name, records in groups]


def pr_curve_figure(title: str, runs: list[tuple[str, RunRecord]], path: Path) -> Path:
    """Test PR curves of each group's best seed."""
    figure, axes = plt.subplots(figsize=(5.5, 4.5))
    chance = None
    for name, record in runs:
        predictions = run_predictions(record.path, "test")
        precision, recall, _ = precision_recall_curve(predictions.failure_labels,
                                                      predictions.failure_probs)
        axes.step(recall, precision, where="post",
                  label=f"{name} (AP {record.scores['test/pr_auc']:.3f}, seed {record.key.seed})")
        chance = predictions.failure_labels.mean()
    if chance is not None:
        axes.axhline(chance, color="grey", linestyle=":", label=f"chance ({chance:.3f})")
    axes.set(xlabel="recall", ylabel="precision", xlim=(0, 1), ylim=(0, 1.02), title=title)
    axes.legend(fontsize=7, loc="upper right")
    return save_figure(figure, path)
