"""Write a split in the PAAD release layout (docs/raw_logs.md), with its ground-truth sidecar.

    train_set/labeled_data_train.csv   image_name, lidar_scan, pred_traj_x, pred_traj_y, label
    train_set/images_train/NNNNNN.jpg
    train_set/truth_train.csv          image_name + the truth columns

Only autonomous frames are rows. Image numbers count every logged step, manual ones included, and
jump between rows (the turn at the headland), so runs show as gaps in the numbering. Workers
simulate logs and write their images under local numbers; the split writer renames them to the
split's numbering and appends the CSV rows in log order.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .labels import failure_labels
from .output import replace_folder, temp_path
from .presets import HORIZON
from .session import TRUTH_COLUMNS, LogSimulation, LogSpec

PAAD_PLAN_POSES = 9  # the PAAD ROS node keeps the first 9 planned poses
HEADLAND_STEPS = 45  # logged steps skipped between two rows (the turn, driven by hand)
CSV_HEADER = "image_name,lidar_scan,pred_traj_x,pred_traj_y,label"


def list_text(values, fmt: str) -> str:
    """A list column as the release writes it: "[a, b, ...]"."""
    return '"[' + ", ".join(fmt.format(v) for v in values) + ']"'


def scan_text(ranges: np.ndarray) -> str:
    return '"[' + ", ".join("inf" if not np.isfinite(r) else f"{r:.3f}"
                            for r in ranges.tolist()) + ']"'


@dataclass
class PaadRow:
    local_index: int
    run: int
    failure: str | None
    mechanism: str | None
    columns: str  # lidar_scan, pred_traj_x, pred_traj_y, already formatted
    truth: object


@dataclass
class PaadLog:
    spec: LogSpec
    steps: int
    image_folder: Path
    rows: list[PaadRow] = field(default_factory=list)


def simulate_paad_log(spec: LogSpec, image_folder: Path) -> PaadLog:
    """Simulate one log; write its images as image_folder/<step>.jpg and return its rows."""
    image_folder.mkdir(parents=True, exist_ok=True)
    log = PaadLog(spec, 0, image_folder)
    for step in LogSimulation(spec).steps(render_manual=False):
        log.steps = step.index + 1
        if not step.autonomous:
            continue
        (image_folder / f"{step.index}.jpg").write_bytes(step.jpeg)
        plan = step.plan[:PAAD_PLAN_POSES]
        columns = ",".join([scan_text(step.ranges), list_text(plan[:, 0], "{:.4f}"),
                            list_text(plan[:, 1], "{:.4f}")])
        log.rows.append(PaadRow(step.index, step.run, step.failure, step.mechanism, columns,
                                 step.truth))
    return log


class PaadSplitWriter:
    """Assembles one split folder under a temporary name; ``finish`` puts it in place."""

    def __init__(self, out: Path, split: str):
        self.final = out / f"{split}_set"
        self.folder = temp_path(self.final)
        self.images = self.folder / f"images_{split}"
        self.images.mkdir(parents=True)
        self.csv = open(self.folder / f"labeled_data_{split}.csv", "w", encoding="utf-8")
        self.truth = open(self.folder / f"truth_{split}.csv", "w", encoding="utf-8")
        self.csv.write(CSV_HEADER + "\n")
        self.truth.write("image_name," + ",".join(TRUTH_COLUMNS) + "\n")
        self.next_number = 0
        self.summary = {"frames": 0, "anomalous": 0, "failures": 0, "logs": 0}

    def add(self, log: PaadLog) -> None:
        runs = sorted({row.run for row in log.rows})
        for run in runs:
            rows = [row for row in log.rows if row.run == run]
            cause, mechanism = rows[-1].failure or "", rows[-1].mechanism or ""
            labels = failure_labels(len(rows), bool(cause), HORIZON)
            for row, label in zip(rows, labels):
                self._write_row(log, row, label, cause, mechanism)
            self.summary["failures"] += bool(cause)
        self.summary["logs"] += 1
        self.next_number += log.steps + HEADLAND_STEPS
        os.rmdir(log.image_folder)

    def _write_row(self, log: PaadLog, row: PaadRow, label: np.ndarray, cause: str,
                   mechanism: str) -> None:
        name = f"{self.next_number + row.local_index:06d}.jpg"
        os.replace(log.image_folder / f"{row.local_index}.jpg", self.images / name)
        self.csv.write(f"{name},{row.columns},{list_text(label, '{:d}')}\n")
        self.truth.write(f"{name},{row.truth.csv_fields(cause, mechanism)}\n")
        self.summary["frames"] += 1
        self.summary["anomalous"] += int(label.max())

    def finish(self) -> dict:
        self.csv.close()
        self.truth.close()
        parts = self.folder / "parts"
        if parts.exists():
            parts.rmdir()
        replace_folder(self.folder, self.final)
        return self.summary

    def abort(self) -> None:
        self.csv.close()
        self.truth.close()
