"""Write one log as a ROS 2 bag (a rosbag2 folder, MCAP storage) with standard message types, plus
its sidecars: the ROS 1 writer's topics and timing (rosbag1_writer.py), with the camera as a JPEG
`CompressedImage` or a raw `rgb8` `Image`, the plan as a `nav_msgs/Path` and autonomy as a
`std_msgs/Bool`."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Iterable

import cv2
import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer

from data_tools.ros_types import (BOOL_MSGTYPE, COMPRESSED_IMAGE_MSGTYPE, DEFAULT_TOPICS,
                                  LASER_SCAN_MSGTYPE, PATH_MSGTYPE, RAW_IMAGE_MSGTYPE,
                                  SIMULATED_RAW_IMAGE_TOPIC, ros2_typestore)

from . import lidar
from .output import temp_path
from .rosbag1_writer import FRAME_IDS, publish_log, write_steps
from .session import Step

IMAGE_KINDS = ("compressed", "raw")
ROSBAG2_VERSION = 9  # metadata.yaml version of Iron and later
ROS_DISTRO = "humble"  # the standard types the bag's definitions are generated from


class Ros2Messages:
    """Builds the ROS 2 messages of one step (the same fields as the ROS 1 ones)."""

    def __init__(self, images: str):
        if images not in IMAGE_KINDS:
            raise ValueError(f"unknown image kind {images!r}; choose from {IMAGE_KINDS}")
        self.raw_images = images == "raw"
        self.store = ros2_typestore(ROS_DISTRO)
        self.types = self.store.types
        self.topics = {**DEFAULT_TOPICS,
                       "image": SIMULATED_RAW_IMAGE_TOPIC if self.raw_images
                       else DEFAULT_TOPICS["image"]}
        self.msgtypes = {"image": RAW_IMAGE_MSGTYPE if self.raw_images
                         else COMPRESSED_IMAGE_MSGTYPE,
                         "scan": LASER_SCAN_MSGTYPE, "plan": PATH_MSGTYPE,
                         "nav_mode": BOOL_MSGTYPE}

    def serialize(self, message, key: str) -> bytes:
        return self.store.serialize_cdr(message, self.msgtypes[key])

    def header(self, key: str, stamp_ns: int):
        stamp = self.types["builtin_interfaces/msg/Time"](sec=stamp_ns // 10**9,
                                                          nanosec=stamp_ns % 10**9)
        return self.types["std_msgs/msg/Header"](stamp=stamp, frame_id=FRAME_IDS[key])

    def image(self, stamp_ns: int, jpeg: bytes):
        header = self.header("image", stamp_ns)
        if not self.raw_images:
            return self.types[COMPRESSED_IMAGE_MSGTYPE](
                header=header, format="jpeg", data=np.frombuffer(jpeg, dtype=np.uint8))
        rgb = cv2.cvtColor(cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR),
                           cv2.COLOR_BGR2RGB)
        height, width = rgb.shape[:2]
        return self.types[RAW_IMAGE_MSGTYPE](header=header, height=height, width=width,
                                             encoding="rgb8", is_bigendian=0, step=width * 3,
                                             data=rgb.ravel())

    def scan(self, stamp_ns: int, ranges: np.ndarray):
        return self.types[LASER_SCAN_MSGTYPE](
            header=self.header("scan", stamp_ns), **lidar.scan_fields(ranges))

    def plan(self, stamp_ns: int, poses: np.ndarray):
        t = self.types
        header = self.header("plan", stamp_ns)
        stamped = [t["geometry_msgs/msg/PoseStamped"](header=header, pose=t["geometry_msgs/msg/Pose"](
            position=t["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=0.0),
            orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=float(np.sin(yaw / 2)),
                                                          w=float(np.cos(yaw / 2)))))
            for x, y, yaw in poses]
        return t[PATH_MSGTYPE](header=header, poses=stamped)

    def nav_mode(self, stamp_ns: int, autonomous: bool):
        return self.types[BOOL_MSGTYPE](data=bool(autonomous))


def write_log(folder: Path, name: str, meta: dict, steps: Iterable[Step],
              rng: np.random.Generator, images: str = "compressed") -> dict:
    """Write the bag folder NAME/ (NAME.mcap, metadata.yaml), NAME.meta.json and NAME.truth.csv
    atomically; return a summary."""
    messages = Ros2Messages(images)
    staging = temp_path(folder / name)
    staging.mkdir()
    tmp_bag = staging / name
    try:
        with Writer(tmp_bag, version=ROSBAG2_VERSION, storage_plugin=StoragePlugin.MCAP) as writer:
            connections = {key: writer.add_connection(messages.topics[key],
                                                      messages.msgtypes[key],
                                                      typestore=messages.store)
                           for key in messages.topics}
            written = write_steps(writer, connections, messages, steps, rng)
        shutil.rmtree(folder / name, ignore_errors=True)  # left by a run killed before its manifest
        return publish_log(folder, name, meta, written, [(tmp_bag, folder / name)])
    finally:
        shutil.rmtree(staging, ignore_errors=True)
