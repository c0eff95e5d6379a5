"""Reading ROS 1 bags (`--format rosbag1`): `*.bag` files, message definitions from the bag, the
custom TerraSentia types known beside them. The conversion itself is `bag.py`'s."""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from rosbags.highlevel import AnyReader, AnyReaderError

from data_tools.convert.common import InputError
from data_tools.convert.profile import RobotProfile
from data_tools.ros_types import terrasentia_typestore

PATTERN = "*.bag"


@contextmanager
def open_bag(path: Path, profile: RobotProfile) -> Iterator[AnyReader]:
    """An open reader of the bag at `path`."""
    try:
        reader = AnyReader([path], default_typestore=terrasentia_typestore())
        reader.open()
    except AnyReaderError as error:
        raise InputError(f"cannot read the bag: {error}") from None
    try:
        yield reader
    finally:
        reader.close()
