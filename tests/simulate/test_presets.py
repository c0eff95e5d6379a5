import pytest

from data_tools.simulate.generate import plan_logs
from data_tools.simulate.presets import PRESETS, get_preset


def test_paper_preset_matches_the_paper_split():
    paper = get_preset("paper")
    train, test = paper.splits
    assert (train.name, train.frames, test.name, test.frames) == ("train", 29_284, "test", 6_869)
    assert train.anomaly_fraction == pytest.approx(2262 / 29284, abs=1e-3)
    assert test.anomaly_fraction == pytest.approx(696 / 6869, abs=1e-3)


def test_every_preset_has_disjoint_train_and_test_logs():
    for preset in PRESETS.values():
        specs = plan_logs(preset, 0)
        assert {s.split for s in specs} == {"train", "test"}
        keys = {tuple(s.seed_sequence().entropy) for s in specs}
        assert len(keys) == len(specs)


def test_sizes_are_ordered():
    def train_frames(name):
        return next(split.frames for split in PRESETS[name].splits if split.name == "train")
    assert PRESETS["tiny"].frames < 500 < PRESETS["demo"].frames < PRESETS["cpu"].frames
    assert train_frames("demo") < train_frames("cpu") < train_frames("paper")


def test_unknown_preset_is_refused():
    with pytest.raises(ValueError):
        get_preset("huge")
