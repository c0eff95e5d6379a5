"""What both converters share: failure labels, draft episodes, labelling and atomic writing,
re-run bookkeeping and the batch summary."""

from __future__ import annotations

import csv
import hashlib
import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from roar_lab.atomic import write_text_atomic
from roar_lab.data.episode import (EpisodeMetadata, EpisodeWriter, Frame, TRUTH_FIELDS,
                                   TRUTH_TEXT_FIELDS,
                                   LIDAR_END_ANGLE_RAD, LIDAR_START_ANGLE_RAD)
from roar_lab.label.labeller import label_sequence
from roar_lab.label.overrides import Override
from roar_lab.label.rules import OcclusionThresholds

TRUTH_FLAGS = ("camera_occluded", "lidar_occluded")
TRUTH_OPTIONAL = ("failure_mechanism", "camera_occlusion_cause", "lidar_occlusion_cause")


@dataclass
class ConvertSettings:
    """Everything a converter needs besides the input path (recorded in each episode)."""

    out_dir: Path
    split: str | None = None
    overwrite: bool = False
    rate_hz: float = 3.0  # logging rate of the dataset (PAAD reference)
    staleness_s: float = 0.5
    horizon: int = 10  # T of the paper
    robot: str = "terrasentia"
    topics: dict[str, str] = field(default_factory=dict)
    images_dir: Path | None = None
    compression: str = "zstd"
    thresholds: OcclusionThresholds = field(default_factory=OcclusionThresholds)
    overrides: list[Override] = field(default_factory=list)
    overrides_file: str | None = None

    def recorded(self, converter: str) -> dict[str, Any]:
        """The settings as written into the episode metadata."""
        return {"name": converter, "rate_hz": self.rate_hz, "staleness_s": self.staleness_s,
                "topics": self.topics, "compression": self.compression,
                "images_dir": str(self.images_dir) if self.images_dir else None}


@dataclass
class DraftFrame:
    """A synchronised sample before occlusion labelling: a `Frame` without `occlusion`."""

    timestamp_ns: int
    jpeg: bytes
    lidar_ranges_m: np.ndarray
    path_xy: np.ndarray
    path_yaw_rad: np.ndarray | None = None
    failure: np.ndarray | None = None
    lidar_start_angle_rad: float = LIDAR_START_ANGLE_RAD
    lidar_end_angle_rad: float = LIDAR_END_ANGLE_RAD
    truth: dict[str, Any] | None = None


@dataclass
class DraftEpisode:
    name: str
    frames: list[DraftFrame]
    ends_in_failure: bool
    source_files: list[str]
    split: str
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass
class SourceReport:
    """What converting one input produced."""

    source: str
    episodes: list[str] = field(default_factory=list)
    frames: int = 0
    dropped_frames: int = 0
    dropped_reasons: dict[str, int] = field(default_factory=dict)
    failures: int = 0
    skipped: bool = False
    warnings: list[str] = field(default_factory=list)

    def drop(self, reason: str, count: int = 1) -> None:
        self.dropped_frames += count
        self.dropped_reasons[reason] = self.dropped_reasons.get(reason, 0) + count


def failure_labels(frame_count: int, failure_index: int | None, horizon: int) -> np.ndarray:
    """Monotone labels: y[t, k] = 1 exactly when t + k >= f (none when there is no failure f)."""
    labels = np.zeros((frame_count, horizon), dtype=np.uint8)
    if failure_index is not None:
        steps_to_failure = failure_index - np.arange(frame_count)[:, None]
        labels[:] = np.arange(horizon)[None, :] >= steps_to_failure
    return labels


def write_draft(draft: DraftEpisode, settings: ConvertSettings, converter: str) -> Path:
    """Label occlusion on the way and write the episode atomically."""
    ranges = np.stack([frame.lidar_ranges_m for frame in draft.frames])
    labels, labeller = label_sequence([frame.jpeg for frame in draft.frames], ranges, draft.name,
                                      settings.thresholds, settings.overrides,
                                      settings.overrides_file)
    metadata = EpisodeMetadata(source_files=draft.source_files, robot=settings.robot,
                               split=draft.split, frame_rate_hz=settings.rate_hz,
                               horizon=settings.horizon, labeller=labeller,
                               converter=settings.recorded(converter),
                               ends_in_failure=draft.ends_in_failure, extra=draft.extra)
    path = settings.out_dir / f"{draft.name}.mcap"
    with EpisodeWriter(path, metadata, compression=settings.compression) as writer:
        for draft_frame, label in zip(draft.frames, labels):
            writer.add_frame(Frame(**vars(draft_frame), occlusion=label))
    return path


# ---- re-runs: a manifest per finished source --------------------------------------------------

def _manifest_path(source: Path, settings: ConvertSettings) -> Path:
    key = hashlib.sha1(str(source.resolve()).encode()).hexdigest()[:10]
    return settings.out_dir / ".manifests" / f"{source.stem}-{key}.json"


def _source_fingerprint(source: Path) -> dict[str, Any]:
    stat = source.stat()
    return {"source": str(source.resolve()), "size": stat.st_size, "mtime_ns": stat.st_mtime_ns}


def finished_report(source: Path, settings: ConvertSettings) -> SourceReport | None:
    """The earlier report when this source was fully converted before and nothing changed."""
    manifest = _manifest_path(source, settings)
    if settings.overwrite or not manifest.exists():
        return None
    record = json.loads(manifest.read_text())
    if record.get("fingerprint") != _source_fingerprint(source):
        return None
    if not all((settings.out_dir / name).exists() for name in record["report"]["episodes"]):
        return None
    report = SourceReport(**record["report"])
    report.skipped = True
    return report


def remove_superseded(source: Path, settings: ConvertSettings, report: SourceReport) -> list[str]:
    """Delete episodes an earlier conversion of this source wrote that this one did not."""
    manifest = _manifest_path(source, settings)
    if not manifest.exists():
        return []
    earlier = json.loads(manifest.read_text())["report"]["episodes"]
    stale = [name for name in earlier if name not in set(report.episodes)]
    for name in stale:
        (settings.out_dir / name).unlink(missing_ok=True)
    return stale


def mark_finished(source: Path, settings: ConvertSettings, report: SourceReport) -> None:
    manifest = _manifest_path(source, settings)
    write_text_atomic(manifest, json.dumps({"fingerprint": _source_fingerprint(source),
                                            "report": asdict(report)}, indent=1))


class SourceJob:
    """Convert one input unless it was finished before; remember it as finished (picklable)."""

    def __init__(self, converter, settings: ConvertSettings):
        self.converter, self.settings = converter, settings

    def __call__(self, source: Path) -> SourceReport:
        if not source.exists():
            raise FileNotFoundError(f"{source}: no such file")
        report = finished_report(source, self.settings)
        if report is None:
            report = self.converter(source)
            for name in remove_superseded(source, self.settings, report):
                report.warnings.append(f"{source}: removed {name}, which this conversion no "
                                       f"longer produces")
            mark_finished(source, self.settings, report)
        return report


# ---- ground-truth sidecars (docs/raw_logs.md) ---------------------------------------------------

def read_truth_csv(path: Path, key_column: str) -> dict[str, np.ndarray]:
    """Columns of a truth sidecar: the key column plus TRUTH_FIELDS, typed.

    The columns of simulator version 2 (TRUTH_OPTIONAL) may be missing from older sidecars.
    """
    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    if not rows:
        raise ValueError(f"{path}: empty ground-truth file")
    missing = [name for name in (key_column, *TRUTH_FIELDS)
               if name not in rows[0] and name not in TRUTH_OPTIONAL]
    if missing:
        raise ValueError(f"{path}: ground-truth file lacks columns {missing}")
    columns: dict[str, np.ndarray] = {}
    for name in (key_column, *TRUTH_FIELDS):
        if name not in rows[0]:
            continue
        values = [row[name] for row in rows]
        if name == "stamp_ns":
            columns[name] = np.array([int(v) for v in values], dtype=np.int64)
        elif name in TRUTH_FLAGS:
            columns[name] = np.array([v.strip() in ("1", "true", "True") for v in values])
        elif name in (*TRUTH_TEXT_FIELDS, "image_name"):
            columns[name] = np.array(values, dtype=object)
        else:
            columns[name] = np.array([float(v) for v in values])
    return columns


def truth_row(columns: dict[str, np.ndarray], index: int) -> dict[str, Any]:
    row: dict[str, Any] = {}
    for name in TRUTH_FIELDS:
        if name not in columns:
            continue
        value = columns[name][index]
        row[name] = (bool(value) if name in TRUTH_FLAGS else str(value)
                     if name in TRUTH_TEXT_FIELDS else float(value))
    if not math.isfinite(row["obstacle_distance_m"]):
        row["obstacle_distance_m"] = math.inf
    return row


def read_meta_sidecar(path: Path) -> dict[str, Any]:
    try:
        return json.loads(path.read_text()) if path.exists() else {}
    except json.JSONDecodeError as error:
        raise ValueError(f"{path}: not valid JSON: {error}") from error
