from pathlib import Path

import numpy as np

from roar_lab.data.windows import (EpisodeInfo, RebalancedSampler, Window, make_windows,
                                   split_validation)


def info(frames: int, fails: bool, name: str = "ep") -> EpisodeInfo:
    failure = np.zeros((frames, 10), np.uint8)
    if fails:
        for t in range(frames):
            failure[t] = np.arange(10) >= frames - 1 - t
    return EpisodeInfo(Path(f"{name}.mcap"), "train", failure, np.zeros((frames, 2), np.float32))


def test_windows_are_contiguous_and_flag_anomalies():
    windows = make_windows([info(20, True), info(5, False), info(16, False)], length=8, stride=8)
    # the stride leaves frames 16-19 of episode 0 out: a last window ends on its last frame;
    # episode 1, shorter than a window, gives one window of its 5 frames
    assert [(w.episode, w.start, w.length) for w in windows] == [
        (0, 0, 8), (0, 8, 8), (0, 12, 8), (1, 0, 5), (2, 0, 8), (2, 8, 8)]
    # failure at frame 19: frames >= 10 have a positive label, so the later windows hit
    assert [w.anomalous for w in windows] == [False, True, True, False, False, False]
    assert make_windows([info(4, True)], length=8, stride=8)[0].anomalous
    assert len(make_windows([info(20, False)], length=8, stride=1)) == 13


def test_every_episode_s_last_frame_is_in_a_window():
    episodes = [info(frames, True) for frames in (1, 5, 8, 9, 15, 23, 31)]
    for stride in (1, 3, 5, 8):
        windows = make_windows(episodes, length=8, stride=stride)
        for index, episode in enumerate(episodes):
            ends = [w.start + w.length for w in windows if w.episode == index]
            assert max(ends) == episode.frames


def test_sampler_rebalances_and_is_seeded_per_epoch():
    windows = [Window(0, i, 8, anomalous=i < 10) for i in range(100)]
    sampler = RebalancedSampler(windows, normal_per_anomalous=1.0, flip_anomalous=True, seed=3)
    first = list(sampler)
    ids = np.array(first) % 200
    flipped = ids % 2 == 1
    assert len(first) == len(sampler) == 40 and flipped.sum() == 10
    assert all(windows[i // 2].anomalous for i in ids[flipped])
    assert sum(not windows[i // 2].anomalous for i in ids) == 20
    assert list(sampler) == first
    sampler.set_epoch(1)
    second = list(sampler)
    assert second != first and min(second) >= 200
    other = RebalancedSampler(windows, 1.0, True, seed=3)
    other.set_epoch(1)
    assert list(other) == second


def test_validation_split_is_by_episode_and_keeps_failures():
    episodes = [info(30, i % 3 == 0, f"e{i}") for i in range(30)]
    train, val = split_validation(episodes, 0.2, seed=0)
    assert {e.path for e in train}.isdisjoint({e.path for e in val})
    assert len(train) + len(val) == 30
    assert any(e.failure.any() for e in val) and any(not e.failure.any() for e in val)
    assert 0.15 <= sum(e.frames for e in val) / 900 <= 0.3


def test_validation_never_takes_every_training_episode_of_a_kind():
    """A short episode drawn first would otherwise take its kind's last one along with it."""
    episodes = [info(35, True, "a"), info(2, False, "b"), info(73, True, "c"),
                info(110, False, "d")]
    for seed in range(20):
        train, val = split_validation(episodes, 0.2, seed=seed)
        assert any(e.failure.any() for e in train) and any(not e.failure.any() for e in train)
        assert any(e.failure.any() for e in val) and any(not e.failure.any() for e in val)
    train, val = split_validation([info(30, True, "lone"), info(30, False, "x"),
                                   info(30, False, "y")], 0.2, seed=0)
    assert len(val) == 2 and "lone" in {e.path.stem for e in val}  # a lone one is held out
