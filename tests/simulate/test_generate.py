"""Determinism, resuming, conflicts and atomic output."""

import dataclasses
import filecmp
import json

import pytest

from data_tools.simulate import generate, get_preset, output, plan_logs
from data_tools.simulate.generate import OutputConflict
from data_tools.simulate.session import LogSimulation, LogSpec


def files_of(folder):
    return sorted(p.relative_to(folder) for p in folder.rglob("*") if p.is_file())


def test_same_seed_gives_identical_bytes(tiny_bags, tmp_path):
    again = tmp_path / "again"
    generate("tiny", 0, "rosbag1", again, jobs=1, progress=False)
    assert files_of(again) == files_of(tiny_bags)
    for relative in files_of(tiny_bags):
        assert filecmp.cmp(tiny_bags / relative, again / relative, shallow=False), relative


def test_different_seeds_differ():
    spec = LogSpec("train", 0, 0, 0, 3.0, 6.0, 10**6)
    first = [s.jpeg for s in LogSimulation(spec).steps()][:5]
    other = [s.jpeg for s in LogSimulation(LogSpec("train", 0, 0, 1, 3.0, 6.0, 10**6)).steps()][:5]
    assert first != other


def test_a_log_whose_last_frame_is_a_failure_ends_with_the_take_over():
    spec = next(s for s in plan_logs(get_preset("tiny"), 0) if s.split == "test")
    steps = LogSimulation(spec, camera=False).steps(render_manual=False)
    first_failure = next(n for n, step in enumerate(
        (step for step in steps if step.autonomous), start=1) if step.failure)
    ended = list(LogSimulation(dataclasses.replace(spec, frame_budget=first_failure),
                               camera=False).steps(render_manual=False))
    assert sum(step.autonomous for step in ended) == first_failure
    assert ended[-2].failure and not ended[-1].autonomous  # the converters see the take-over


def test_formats_share_the_physics(tiny_bags, tiny_paad):
    bags = json.loads((tiny_bags / "simulation.json").read_text())
    paad = json.loads((tiny_paad / "simulation.json").read_text())
    for split in ("train", "test"):
        frames = sum(u["frames"] for u in bags["units"].values() if u["split"] == split)
        failures = sum(u["failures"] for u in bags["units"].values() if u["split"] == split)
        assert (frames, failures) == (paad["units"][split]["frames"],
                                      paad["units"][split]["failures"])


def test_rerun_resumes_and_other_settings_are_refused(tmp_path):
    out = tmp_path / "out"
    generate("tiny", 0, "paad", out, progress=False)
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}
    generate("tiny", 0, "paad", out, progress=False)  # nothing to do
    after = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()
             if p.name != "simulation.json"}
    assert all(before[p] == t for p, t in after.items())
    with pytest.raises(OutputConflict):
        generate("tiny", 1, "paad", out, progress=False)
    generate("tiny", 1, "paad", out, overwrite=True, progress=False)
    assert json.loads((out / "simulation.json").read_text())["seed"] == 1


def test_an_interrupted_run_leaves_no_partial_files(tmp_path, monkeypatch):
    out = tmp_path / "out"
    from data_tools.simulate import rosbag1_writer

    real = rosbag1_writer._write_step
    calls = {"n": 0}

    def failing(*args):
        calls["n"] += 1
        if calls["n"] == 40:
            raise KeyboardInterrupt
        return real(*args)

    monkeypatch.setattr(rosbag1_writer, "_write_step", failing)
    with pytest.raises(KeyboardInterrupt):
        generate("tiny", 0, "rosbag1", out, jobs=1, progress=False)
    assert not list(out.rglob("*.bag")) and not list(out.rglob("*.truth.csv"))
    assert not list(out.rglob(f"{output.TEMP_PREFIX}*"))
    (out / "train" / f"{output.TEMP_PREFIX}99-x.bag.part").write_bytes(b"killed")  # SIGKILL
    monkeypatch.setattr(rosbag1_writer, "_write_step", real)
    generate("tiny", 0, "rosbag1", out, jobs=1, progress=False)  # the next run cleans up
    assert not list(out.rglob(f"{output.TEMP_PREFIX}*"))
    assert len(list(out.rglob("*.bag"))) == 3
