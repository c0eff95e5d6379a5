"""Shared simulator outputs: the tiny preset in both formats, generated once per test session
(the simulator tests and the converters' hostile-input tests build on them)."""

from __future__ import annotations

import pytest

from data_tools.simulate import generate


@pytest.fixture(scope="session")
def tiny_bags(tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny_bags")
    generate("tiny", 0, "rosbag1", out, jobs=2, progress=False)
    return out


@pytest.fixture(scope="session")
def tiny_paad(tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny_paad")
    generate("tiny", 0, "paad", out, jobs=2, progress=False)
    return out
