"""Manual occlusion overrides: a CSV file applied on top of the automatic labels.

Format (header required, `#` starts a comment line):

    episode,start_frame,end_frame,sensor,value
    field3_run002,120,131,camera,0

`episode` is the episode file's stem, frames are inclusive, `sensor` is `camera` or `lidar`, `value`
is 0 or 1. Overridden flags are recorded with source `manual`. Errors and warnings name the file's
line (comment lines counted); `override_problems` lists rows that touch no frame.
"""

from __future__ import annotations

import argparse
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
    line: int = dataclasses.field(default=0, compare=False)  # in the overrides file


def read_overrides(path: str | Path) -> list[Override]:
    """Parse an overrides file; errors name the file and line."""
    path = Path(path)
    rows = [(number, fields) for number, fields in _numbered_rows(path)]
    if not rows or tuple(f.strip() for f in rows[0][1]) != COLUMNS:
        raise ValueError(f"{path}: header must be {','.join(COLUMNS)}")
    overrides = []
    for line_number, fields in rows[1:]:
        try:
            overrides.append(_parse_row(fields, line_number))
        except ValueError as error:
            raise ValueError(f"{path}: line {line_number}: {error}") from error
    return overrides


def overrides_from_args(parser: argparse.ArgumentParser, path: Path | None) -> list[Override]:
    """The rows of an --overrides file (none without one); a bad file is a usage error."""
    if path is None:
        return []
    try:
        return read_overrides(path)
    except (OSError, ValueError) as error:
        parser.error(f"--overrides: {error}")


def _numbered_rows(path: Path):
    """(line number, fields) of each line that is not blank or a comment."""
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        if line.strip() and not line.lstrip().startswith("#"):
            yield number, next(csv.reader([line]))


def _parse_row(fields: list[str], line_number: int) -> Override:
    if len(fields) != len(COLUMNS):
        raise ValueError(f"expected {len(COLUMNS)} fields ({','.join(COLUMNS)}), got "
                         f"{len(fields)}")
    episode, start, end, sensor, value = (field.strip() for field in fields)
    try:
        start_frame, end_frame = int(start), int(end)
    except ValueError:
        raise ValueError(f"start_frame and end_frame must be whole numbers, got {start!r} and "
                         f"{end!r}") from None
    if sensor not in SENSORS:
        raise ValueError(f"sensor must be camera or lidar, got {sensor!r}")
    if start_frame < 0 or end_frame < start_frame:
        raise ValueError(f"need 0 <= start_frame <= end_frame, got {start_frame} and {end_frame}")
    return Override(episode, start_frame, end_frame, sensor, _parse_flag(value), line_number)


def override_problems(overrides: list[Override], episode_frames: dict[str, int],
                      path: str | Path | None) -> list[str]:
    """Warnings for rows that name no episode here or reach past their episode's last frame."""
    problems = []
    for override in overrides:
        where = f"{path}: line {override.line}"
        frames = episode_frames.get(override.episode)
        if frames is None:
            problems.append(f"{where}: no episode named {override.episode!r}; row ignored")
        elif override.end_frame >= frames:
            problems.append(f"{where}: frames {max(override.start_frame, frames)}-"
                            f"{override.end_frame} are past the end of {override.episode} "
                            f"({frames} frames); ignored")
    return problems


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
        for index in range(override.start_frame, last + 1):
            changes = {f"{override.sensor}_occluded": override.value,
                       f"{override.sensor}_source": "manual"}
            labels[index] = dataclasses.replace(labels[index], **changes)
            touched.add(index)
    return labels, len(touched)
