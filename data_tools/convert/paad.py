"""PAAD release (CSV + image folder) -> episodes.

Rows are in time order. An episode breaks where the numbering of `image_name` jumps (frames of a
manual period were not exported) and after a row whose failure label is positive at k = 0 (the
take-over frame). Labels are kept as they are. Frame times are `image number / rate` (the CSV has no
clock). Source JPEGs are passed through unchanged; other image types are encoded to JPEG.
"""

from __future__ import annotations

import csv
import re
from pathlib import Path

import cv2
import numpy as np

from data_tools.convert.common import (ConvertSettings, DraftEpisode, DraftFrame, SourceReport,
                                       read_truth_csv, truth_row, write_draft)
from roar_lab.data.episode import LIDAR_BEAMS

COLUMNS = ("image_name", "lidar_scan", "pred_traj_x", "pred_traj_y", "label")
JPEG_MAGIC = b"\xff\xd8"
SPLIT_FROM_NAME = re.compile(r"_(train|test)\.csv$")


def parse_list(text: str, column: str, where: str) -> np.ndarray:
    """A list column written as "[a, b, ...]"."""
    body = text.strip()
    if not (body.startswith("[") and body.endswith("]")):
        raise ValueError(f"{where}: column {column} is not a list \"[a, b, ...]\"")
    values = np.array([float(v) for v in body[1:-1].split(",") if v.strip()], dtype=np.float64)
    return values


def image_number(name: str) -> int | None:
    digits = re.findall(r"\d+", Path(name).stem)
    return int(digits[-1]) if digits else None


def default_images_dir(csv_path: Path) -> Path:
    candidates = sorted(p for p in csv_path.parent.glob("images*") if p.is_dir())
    if len(candidates) != 1:
        raise ValueError(f"{csv_path}: expected one images* folder beside the CSV, found "
                         f"{[p.name for p in candidates]}; pass --images DIR")
    return candidates[0]


class PaadConverter:
    """Converts one PAAD-format CSV."""

    def __init__(self, settings: ConvertSettings):
        self.settings = settings
        self.period_ns = int(round(1e9 / settings.rate_hz))

    def __call__(self, csv_path: Path) -> SourceReport:
        csv_path = Path(csv_path)
        report = SourceReport(source=str(csv_path))
        split = self.settings.split or _split_from_name(csv_path)
        images_dir = self.settings.images_dir or default_images_dir(csv_path)
        truth = self._truth(csv_path, split)
        with open(csv_path, newline="") as handle:
            reader = csv.DictReader(handle)
            missing = [c for c in COLUMNS if c not in (reader.fieldnames or [])]
            if missing:
                raise ValueError(f"{csv_path}: missing columns {missing}")
            frames: list[DraftFrame] = []
            previous_number = None
            for row_number, row in enumerate(reader, start=2):
                where = f"{csv_path}: row {row_number} ({row.get('image_name')})"
                number = image_number(row["image_name"])
                if frames and number is not None and previous_number is not None \
                        and number != previous_number + 1:
                    self._flush(frames, False, csv_path, split, images_dir, report)
                    frames = []
                previous_number = number
                frame = self._frame(row, row_number, number, where, images_dir, truth, report)
                if frame is None:
                    continue
                frames.append(frame)
                if frame.failure[0]:
                    self._flush(frames, True, csv_path, split, images_dir, report)
                    frames = []
            self._flush(frames, False, csv_path, split, images_dir, report)
        return report

    def _truth(self, csv_path: Path, split: str):
        truth_path = csv_path.parent / f"truth_{split}.csv"
        if not truth_path.exists():
            return None
        columns = read_truth_csv(truth_path, "image_name")
        return columns, {name: i for i, name in enumerate(columns["image_name"])}

    def _frame(self, row, row_number, number, where, images_dir, truth, report):
        try:
            ranges = parse_list(row["lidar_scan"], "lidar_scan", where).astype(np.float32)
            xs = parse_list(row["pred_traj_x"], "pred_traj_x", where)
            ys = parse_list(row["pred_traj_y"], "pred_traj_y", where)
            label = parse_list(row["label"], "label", where)
        except ValueError as error:
            report.warnings.append(str(error))
            report.drop("unparsable row")
            return None
        if len(label) != self.settings.horizon:
            raise ValueError(f"{where}: label has {len(label)} values, horizon is "
                             f"{self.settings.horizon} (--horizon)")
        if len(ranges) != LIDAR_BEAMS or len(xs) != len(ys):
            report.warnings.append(f"{where}: lidar_scan has {len(ranges)} values (expected "
                                   f"{LIDAR_BEAMS}) or path x/y lengths differ; frame dropped")
            report.drop("bad scan or path")
            return None
        image_path = images_dir / row["image_name"]
        if not image_path.exists():
            report.warnings.append(f"{where}: image {image_path} is missing; frame dropped")
            report.drop("missing image")
            return None
        try:
            jpeg = _as_jpeg(image_path.read_bytes(), image_path)
        except ValueError as error:
            report.warnings.append(f"{where}: {error}; frame dropped")
            report.drop("undecodable image")
            return None
        frame_truth = None
        if truth is not None:
            columns, row_of = truth
            if row["image_name"] not in row_of:
                raise ValueError(f"{where}: no ground-truth row for this image")
            frame_truth = truth_row(columns, row_of[row["image_name"]])
        time_index = number if number is not None else row_number
        return DraftFrame(timestamp_ns=(time_index + 1) * self.period_ns, jpeg=jpeg,
                          lidar_ranges_m=ranges,
                          path_xy=np.stack([xs, ys], axis=1).astype(np.float32),
                          failure=(label > 0.5).astype(np.uint8), truth=frame_truth)

    def _flush(self, frames, ends_in_failure, csv_path, split, images_dir, report) -> None:
        if not frames:
            return
        name = f"{csv_path.stem}_{len(report.episodes):04d}"
        draft = DraftEpisode(name=name, frames=frames, ends_in_failure=ends_in_failure,
                             source_files=[str(csv_path), str(images_dir)], split=split)
        path = write_draft(draft, self.settings, "paad")
        report.episodes.append(path.name)
        report.frames += len(frames)
        report.failures += int(ends_in_failure)


def _split_from_name(csv_path: Path) -> str:
    match = SPLIT_FROM_NAME.search(csv_path.name)
    return match.group(1) if match else "unknown"


def _as_jpeg(data: bytes, path: Path) -> bytes:
    if data[:2] == JPEG_MAGIC:
        return data
    image = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_COLOR)
    if image is None:
        raise ValueError(f"{path}: image does not decode")
    return cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 95])[1].tobytes()
