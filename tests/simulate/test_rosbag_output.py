"""The bags the tiny preset writes: topics, types, timing, sidecars."""

import csv
import json
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader

from data_tools.ros_types import DEFAULT_TOPICS, TOPIC_MSGTYPES, terrasentia_typestore

TRUTH_HEADER = ["stamp_ns", "camera_occluded", "lidar_occluded", "obstacle_distance_m",
                "failure_cause", "heading_rad", "distance_ratio", "failure_mechanism",
                "camera_occlusion_cause", "lidar_occlusion_cause"]


def read_bag(path: Path):
    messages = {key: [] for key in DEFAULT_TOPICS}
    key_of = {topic: key for key, topic in DEFAULT_TOPICS.items()}
    with AnyReader([path], default_typestore=terrasentia_typestore()) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        for connection, t, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            messages[key_of[connection.topic]].append((t, msg))
    return types, messages


def test_each_log_has_its_sidecars_and_split(tiny_bags):
    bags = sorted(tiny_bags.rglob("*.bag"))
    assert {p.parent.name for p in bags} == {"train", "test"}
    for bag in bags:
        meta = json.loads(bag.with_suffix(".meta.json").read_text())
        assert meta["split"] == bag.parent.name
        assert bag.with_suffix(".truth.csv").exists()
    assert not list(tiny_bags.rglob(".simulate-tmp-*"))


def test_topics_types_and_one_message_per_step(tiny_bags):
    bag = sorted(tiny_bags.rglob("*.bag"))[0]
    types, messages = read_bag(bag)
    assert types == {DEFAULT_TOPICS[k]: TOPIC_MSGTYPES[k] for k in DEFAULT_TOPICS}
    steps = len(messages["nav_mode"])
    assert len(messages["image"]) == len(messages["scan"]) == steps
    autonomous = sum(m.drive_mode == 2 for _, m in messages["nav_mode"])
    assert len(messages["plan"]) == autonomous  # the planner publishes only while autonomous


def test_message_contents(tiny_bags):
    bag = sorted(tiny_bags.rglob("*.bag"))[0]
    _, messages = read_bag(bag)
    _, image = messages["image"][0]
    assert image.format == "jpeg" and bytes(image.data[:2]) == b"\xff\xd8"
    _, scan = messages["scan"][0]
    assert len(scan.ranges) == 1081
    assert np.isclose(scan.angle_min, -0.75 * np.pi) and np.isclose(scan.angle_max, 0.75 * np.pi)
    assert np.isclose(scan.angle_increment, np.radians(0.25))
    assert scan.range_min > 0 and scan.range_max == 10.0
    _, plan = messages["plan"][0]
    xs = np.array([p.position.x for p in plan.poses])
    assert len(xs) == 19 and (np.diff(xs) > 0).all() and xs[0] > 0


def test_take_overs_follow_failures(tiny_bags):
    for bag in sorted(tiny_bags.rglob("*.bag")):
        _, messages = read_bag(bag)
        modes = [m.drive_mode for _, m in messages["nav_mode"]]
        takeovers = sum(a == 2 and b == 1 for a, b in zip(modes, modes[1:]))
        rows = list(csv.DictReader(bag.with_suffix(".truth.csv").open()))
        assert list(rows[0]) == TRUTH_HEADER
        assert len(rows) == len(modes)
        causes = [r["failure_cause"] for r in rows]
        ended = sum(1 for a, b, c in zip(modes, modes[1:], causes) if a == 2 and b == 1 and c)
        assert ended == takeovers
        assert modes[0] == 2


def test_each_steps_messages_precede_the_step_and_follow_the_previous_one(tiny_bags):
    bag = sorted(tiny_bags.rglob("*.bag"))[0]
    _, messages = read_bag(bag)
    nav = np.array([t for t, _ in messages["nav_mode"]])
    period = np.diff(nav)
    assert np.all(np.abs(period - 1e9 / 3) < 5e6)  # 3 Hz with a few ms of jitter
    for key in ("image", "scan"):
        t = np.array([t for t, _ in messages[key]])
        assert np.all(t < nav) and np.all(t[1:] > nav[:-1])
    rows = list(csv.DictReader(bag.with_suffix(".truth.csv").open()))
    truth_stamps = np.array([int(r["stamp_ns"]) for r in rows])
    assert np.all(truth_stamps <= nav)
