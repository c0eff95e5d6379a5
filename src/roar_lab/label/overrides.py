"""Manual occlusion overrides: a CSV file applied on top of the automatic labels.

Format (header required, `#` starts a comment line):

    episode,start_frame,end_frame,sensor,value
    field3_run002,120,131,camera,0

`episode` is the episode file's stem, frames are inclusive, `sensor` is `camera` or `lidar`, `value`
is 0 or 1. Overridden flags are recorded with source `manual`.
"""

from __future__ import annotations

import csv
import dataclasses
from dataclasses import dataclass
from pathlib import Path

from roar_lab.data.episode import OcclusionLabel

SENSORS = ("camera", "lidar")
COLUMNS = ("episode", "start_frame", "end_frame", "sensor", "value")


@dataclass(frozen=True)
class Override:
    episode: str
    start_frame: int
    end_frame: int
    sensor: str
    value: bool


def read_overrides(path: str | Path) -> list[Override]:
    """Parse an overrides file; errors name the file and line."""
    path = Path(path)
    lines = [line for line in path.read_text().splitlines() if not line.lstrip().startswith("#")]
    reader = csv.DictReader(lines)
    if reader.fieldnames is None or tuple(f.strip() for f in reader.fieldnames) != COLUMNS:
        raise ValueError(f"{path}: header must be {','.join(COLUMNS)}")
    overrides = []
    for line_number, row in enumerate(reader, start=2):
        try:
            override = Override(row["episode"].strip(), int(row["start_frame"]),
                                int(row["end_frame"]), row["sensor"].strip(),
                                _parse_flag(row["value"]))
        except (TypeError, ValueError, AttributeError) as error:
            raise ValueError(f"{path}: line {line_number}: {error}") from error
        if override.sensor not in SENSORS:
            raise ValueError(f"{path}: line {line_number}: sensor must be camera or lidar")
        if override.end_frame < override.start_frame:
            raise ValueError(f"{path}: line {line_number}: end_frame before start_frame")
        overrides.append(override)
    return overrides


def _parse_flag(text: str) -> bool:
    value = text.strip()
    if value not in ("0", "1"):
        raise ValueError(f"value must be 0 or 1, got {value!r}")
    return value == "1"


def apply_overrides(labels: list[OcclusionLabel], episode: str,
                    overrides: list[Override]) -> tuple[list[OcclusionLabel], int]:
    """Labels with this episode's overrides applied, and how many frames were changed by hand."""
    labels = list(labels)
    touched: set[int] = set()
    for override in overrides:
        if override.episode != episode:
            continue
        last = min(override.end_frame, len(labels) - 1)
        for index in range(max(override.start_frame, 0), last + 1):
            changes = {f"{override.sensor}_occluded": override.value,
                       f"{override.sensor}_source": "manual"}
            labels[index] = dataclasses.replace(labels[index], **changes)
            touched.add(index)
    return labels, len(touched)
