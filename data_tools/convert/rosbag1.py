"""ROS 1 bags -> episodes: resample at the logging rate, split at take-overs, label failures.

Each frame (every 1/rate seconds of an autonomous segment, on the bag's receive-time clock) takes
the latest image, scan and plan at or before its time; a frame whose inputs are missing or older
than the staleness bound is dropped and counted. A segment runs while `drive_mode` is 2; a switch
to manual (1) is a failure at that time, and the episode ends with the last frame before it.
A message that cannot be used (an image that does not decode, a scan of the wrong size, a plan
with no or non-finite poses) is skipped with a warning: its frame takes the message before, within
the staleness bound, or is dropped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.highlevel import AnyReader

from data_tools.convert.common import (ConvertSettings, DraftEpisode, DraftFrame, SourceReport,
                                       check_jpeg, check_path, failure_labels, read_meta_sidecar,
                                       read_truth_csv, truth_row, write_draft)
from data_tools.ros_types import (DEFAULT_TOPICS, DRIVE_MODE_AUTONOMOUS, DRIVE_MODE_MANUAL,
                                  terrasentia_typestore)
from roar_lab.data.episode import LIDAR_BEAMS

SENSOR_KEYS = ("image", "scan", "plan")


@dataclass
class _Segment:
    """An autonomous segment being collected."""

    start_ns: int
    frames: list[DraftFrame] = field(default_factory=list)
    next_grid: int = 0


class BagConverter:
    """Converts one bag (picklable settings, for worker processes)."""

    def __init__(self, settings: ConvertSettings):
        self.settings = settings
        self.topics = {**DEFAULT_TOPICS, **settings.topics}
        self.period_ns = int(round(1e9 / settings.rate_hz))
        self.staleness_ns = int(settings.staleness_s * 1e9)

    def __call__(self, bag_path: Path, prefix: str, folder: Path) -> SourceReport:
        """Convert one bag into episodes `PREFIX_NNN.mcap` in `folder`."""
        bag_path = Path(bag_path)
        report = SourceReport(source=str(bag_path))
        meta = read_meta_sidecar(bag_path.with_suffix(".meta.json"))
        split = self.settings.split or meta.get("split", "unknown")
        truth_file = bag_path.with_suffix(".truth.csv")
        truth = read_truth_csv(truth_file, "stamp_ns") if truth_file.exists() else None
        run = _BagRun(self, bag_path, report, split, meta, truth, prefix, folder)
        run.convert()
        return report


class _BagRun:
    """State of one bag's conversion: latest messages, the open segment, the episodes written."""

    def __init__(self, converter: BagConverter, bag_path: Path, report: SourceReport, split: str,
                 meta: dict[str, Any], truth: dict[str, np.ndarray] | None, prefix: str,
                 folder: Path):
        self.converter, self.settings = converter, converter.settings
        self.bag_path, self.report, self.split, self.meta, self.truth = (
            bag_path, report, split, meta, truth)
        self.prefix, self.folder = prefix, folder
        self.latest: dict[str, tuple[int, Any]] = {}
        self.segment: _Segment | None = None
        self.last_stamp: dict[str, int] = {}
        self.repeated_stamps: dict[str, int] = {}

    def convert(self) -> None:
        typestore = terrasentia_typestore()
        with AnyReader([self.bag_path], default_typestore=typestore) as reader:
            connections = self._connections(reader)
            key_of = {conn.id: key for key, conns in connections.items() for conn in conns}
            last_time = None
            counts = dict.fromkeys(connections, 0)
            for connection, time_ns, raw in reader.messages(
                    connections=[c for conns in connections.values() for c in conns]):
                self._emit_frames_before(time_ns)
                key = key_of[connection.id]
                self._count_repeated_stamp(key, time_ns)
                self._handle(key, time_ns, reader.deserialize(raw, connection.msgtype))
                counts[key] += 1
                last_time = time_ns
            if counts["nav_mode"] == 0:
                raise ValueError(f"{self.bag_path}: no drive-mode messages on "
                                 f"{self.converter.topics['nav_mode']}: cannot tell autonomous "
                                 f"runs (the bag holds {sum(counts.values())} messages)")
            if self.segment is not None and last_time is not None:
                self._emit_frames_before(last_time + 1)
                self._close_segment(failed=False)
        for key, repeats in self.repeated_stamps.items():
            self.report.warn("timestamps", f"{self.bag_path}: {repeats} of {counts[key]} {key} "
                                           f"messages share the time of the {key} message before")

    def _count_repeated_stamp(self, key: str, time_ns: int) -> None:
        if self.last_stamp.get(key) == time_ns:
            self.repeated_stamps[key] = self.repeated_stamps.get(key, 0) + 1
        self.last_stamp[key] = time_ns

    def _connections(self, reader: AnyReader) -> dict[str, list]:
        connections = {}
        for key, topic in self.converter.topics.items():
            matching = [conn for conn in reader.connections if conn.topic == topic]
            if not matching:
                raise ValueError(f"{self.bag_path}: no topic {topic} ({key}); "
                                 f"use --topics {key}=TOPIC to map another one")
            connections[key] = matching
        return connections

    def _handle(self, key: str, time_ns: int, message: Any) -> None:
        if key == "nav_mode":
            self._handle_mode(time_ns, int(message.drive_mode))
            return
        try:
            value = _decode_sensor(key, message)
        except ValueError as error:
            segment = self.segment
            frame = f"before frame {len(segment.frames)} of the autonomous run from " \
                f"t={segment.start_ns} ns" if segment else "outside an autonomous run"
            self.report.warn(f"bad {key}", f"{self.bag_path}: {key} message at t={time_ns} ns "
                                           f"({frame}) skipped: {error}")
            return
        self.latest[key] = (time_ns, value)

    def _handle_mode(self, time_ns: int, drive_mode: int) -> None:
        autonomous = drive_mode == DRIVE_MODE_AUTONOMOUS
        if autonomous and self.segment is None:
            self.segment = _Segment(start_ns=time_ns)
        elif not autonomous and self.segment is not None:
            self._close_segment(failed=drive_mode == DRIVE_MODE_MANUAL)

    def _emit_frames_before(self, time_ns: int) -> None:
        """Emit every grid frame of the open segment strictly before `time_ns`."""
        segment = self.segment
        if segment is None:
            return
        while segment.start_ns + segment.next_grid * self.converter.period_ns < time_ns:
            grid_time = segment.start_ns + segment.next_grid * self.converter.period_ns
            frame = self._frame_at(grid_time)
            if frame is not None:
                segment.frames.append(frame)
            segment.next_grid += 1

    def _frame_at(self, grid_time: int) -> DraftFrame | None:
        for key in SENSOR_KEYS:
            if key not in self.latest:
                self.report.drop(f"no {key} yet")
                return None
            if grid_time - self.latest[key][0] > self.converter.staleness_ns:
                self.report.drop(f"stale {key}")
                return None
        truth = None
        if self.truth is not None:
            row = int(np.searchsorted(self.truth["stamp_ns"], grid_time, side="right")) - 1
            if row < 0 or grid_time - self.truth["stamp_ns"][row] > self.converter.staleness_ns:
                self.report.drop("stale ground truth")
                return None
            truth = truth_row(self.truth, row)
        jpeg = self.latest["image"][1]
        ranges, start_angle, end_angle = self.latest["scan"][1]
        path_xy, path_yaw = self.latest["plan"][1]
        return DraftFrame(timestamp_ns=grid_time, jpeg=jpeg, lidar_ranges_m=ranges,
                          path_xy=path_xy, path_yaw_rad=path_yaw, lidar_start_angle_rad=start_angle,
                          lidar_end_angle_rad=end_angle, truth=truth)

    def _close_segment(self, failed: bool) -> None:
        segment, self.segment = self.segment, None
        if not segment.frames:
            self.report.warn("empty run", f"{self.bag_path}: autonomous segment at "
                                        f"t={segment.start_ns} ns has no complete frame")
            return
        failure_index = len(segment.frames) - 1 if failed else None
        labels = failure_labels(len(segment.frames), failure_index, self.settings.horizon)
        for frame, label in zip(segment.frames, labels):
            frame.failure = label
        name = f"{self.prefix}_{len(self.report.episodes):03d}"
        extra = {key: value for key, value in self.meta.items() if key != "split"}
        draft = DraftEpisode(name=name, frames=segment.frames, ends_in_failure=failed,
                             source_files=[str(self.bag_path.resolve())], split=self.split,
                             extra=extra)
        path = write_draft(draft, self.settings, "rosbag1", self.folder)
        self.report.add_episode(path, len(segment.frames), failed)


def _decode_sensor(key: str, message: Any):
    if key == "image":
        data = bytes(message.data)
        if "jpeg" not in message.format.lower() and "jpg" not in message.format.lower():
            raise ValueError(f"image format {message.format!r} is not JPEG")
        check_jpeg(data)
        return data
    if key == "scan":
        ranges = np.asarray(message.ranges, dtype=np.float32)
        if len(ranges) != LIDAR_BEAMS:
            raise ValueError(f"scan has {len(ranges)} ranges, expected {LIDAR_BEAMS}")
        return ranges, float(message.angle_min), float(message.angle_max)
    poses = message.poses
    path_xy = np.array([(p.position.x, p.position.y) for p in poses], dtype=np.float32)
    path_yaw = np.array([2.0 * math.atan2(p.orientation.z, p.orientation.w) for p in poses],
                        dtype=np.float32)
    path_xy = path_xy.reshape(-1, 2)
    check_path(np.column_stack([path_xy, path_yaw]))
    return path_xy, path_yaw
