"""Reading ROS 2 bags (`--format rosbag2`): a rosbag2 folder (metadata.yaml with .db3 or .mcap
files), a bare `.mcap` file recorded by `ros2 bag`, or a folder searched for either. Message
definitions come from the bag where it has them (MCAP, and sqlite3 bags of recent
distributions) and otherwise from the ROS 2 distribution of the profile (`--ros-distro`). The
conversion itself is `bag.py`'s."""

from __future__ import annotations

import struct
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from rosbags.highlevel import AnyReader, AnyReaderError

from data_tools.convert.common import InputError
from data_tools.convert.profile import RobotProfile
from data_tools.ros_types import ros2_typestore

METADATA_FILE = "metadata.yaml"
MCAP_MAGIC = b"\x89MCAP0\r\n"
ROS2_PROFILE = "ros2"
DESCRIPTION = "rosbag2 folders (metadata.yaml) or ros2 .mcap files"


def mcap_profile(path: Path) -> str | None:
    """The profile in an MCAP file's header ("ros2" for `ros2 bag`), None if not an MCAP file."""
    try:
        with open(path, "rb") as handle:
            head = handle.read(8 + 1 + 8 + 4)
            if len(head) < 21 or head[:8] != MCAP_MAGIC or head[8] != 0x01:
                return None
            (length,) = struct.unpack("<I", head[17:21])
            return handle.read(min(length, 64)).decode("utf-8", "replace")
    except OSError:
        return None


def find_bags(inputs: list[Path]) -> list[Path]:
    """The inputs named, and in the folders given: the rosbag2 folders and the bare ROS 2 .mcap
    files outside them (hidden names skipped), each once."""
    found: dict[Path, Path] = {}
    for path in inputs:
        for source in _search(path) if path.is_dir() and not _is_bag_folder(path) else [path]:
            found.setdefault(source.resolve(), source)
    return list(found.values())


def _is_bag_folder(path: Path) -> bool:
    return (path / METADATA_FILE).is_file()


def _search(folder: Path) -> Iterator[Path]:
    for entry in sorted(folder.iterdir()):
        if entry.name.startswith("."):
            continue
        if entry.is_dir():
            yield from [entry] if _is_bag_folder(entry) else _search(entry)
        elif entry.suffix == ".mcap" and mcap_profile(entry) == ROS2_PROFILE:
            yield entry


@contextmanager
def open_bag(path: Path, profile: RobotProfile) -> Iterator[AnyReader]:
    """An open reader of the bag at `path` that knows the types of the profile's topics."""
    if path.is_dir() and not _is_bag_folder(path):
        raise InputError(f"not a rosbag2 folder (no {METADATA_FILE})")
    if path.is_file() and path.suffix == ".mcap" and mcap_profile(path) != ROS2_PROFILE:
        raise InputError(f"not a ROS 2 bag (MCAP profile {mcap_profile(path)!r}, expected "
                         f"{ROS2_PROFILE!r})")
    distro_types = ros2_typestore(profile.ros_distro)
    try:
        reader = AnyReader([path], default_typestore=distro_types)
        reader.open()
    except AnyReaderError as error:
        raise InputError(f"cannot read the bag: {error}") from None
    try:
        _add_missing_types(reader, distro_types, profile)
        yield reader
    finally:
        reader.close()


def _add_missing_types(reader: AnyReader, distro_types, profile: RobotProfile) -> None:
    """Types of the profile's topics that the bag does not define, from the distribution."""
    wanted = {conn.msgtype: conn.topic for conn in reader.connections
              if conn.topic in profile.topics.values()}
    missing = [msgtype for msgtype in wanted if msgtype not in reader.typestore.fielddefs]
    if not missing:
        return
    unknown = [msgtype for msgtype in missing if msgtype not in distro_types.fielddefs]
    if unknown:
        raise InputError("; ".join(
            f"topic {wanted[msgtype]} has type {msgtype}, which the bag does not define and "
            f"ROS 2 {profile.ros_distro} (--ros-distro) does not have" for msgtype in unknown))
    reader.typestore.register({name: definition for name, definition
                               in distro_types.fielddefs.items()
                               if name not in reader.typestore.fielddefs})
