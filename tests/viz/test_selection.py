import numpy as np
import pytest

from roar_lab.viz.selection import (FrameRange, SelectionConfig, frame_errors, frames_to_show,
                                    reason_masks, runs, select_frames)

N, T = 30, 4


def episode():
    """Failure labelled at frames 10..14; predicted at 12..14 and (falsely) at 3..4 and 25."""
    labels = np.zeros((N, T))
    labels[10:15] = 1
    probs = np.full((N, T), 0.1)
    probs[12:15] = 0.9
    probs[3:5] = 0.7
    probs[25] = 0.95
    occluded = np.zeros((N, 2), dtype=bool)
    occluded[20:23, 1] = True
    return probs, labels, occluded


def test_runs():
    assert runs(np.array([1, 1, 0, 1, 0, 0, 1], bool)) == [(0, 2), (3, 4), (6, 7)]
    assert runs(np.zeros(3, bool)) == []


def test_reason_masks_and_errors():
    probs, labels, occluded = episode()
    masks = reason_masks(probs, labels, occluded, 0.5)
    assert runs(masks["failure"]) == [(10, 15)]
    assert runs(masks["miss"]) == [(10, 12)]
    assert runs(masks["false_alarm"]) == [(3, 5), (25, 26)]
    assert runs(masks["occlusion"]) == [(20, 23)]
    np.testing.assert_allclose(frame_errors(probs, labels)[[0, 10, 12, 25]], [0.1, 0.9, 0.1, 0.95])


def test_events_ranked_by_error_with_context_before_each():
    probs, labels, occluded = episode()
    ranges = select_frames(probs, labels, occluded, SelectionConfig(context=4))
    assert ranges == [
        FrameRange(21, 25, 26, "false_alarm", pytest.approx(0.95)),
        FrameRange(6, 10, 15, "failure", pytest.approx(0.9)),
        FrameRange(6, 10, 12, "miss", pytest.approx(0.9)),
        FrameRange(0, 3, 5, "false_alarm", pytest.approx(0.7)),
        FrameRange(16, 20, 23, "occlusion", pytest.approx(0.1)),
    ]
    assert frames_to_show(ranges).tolist() == [*range(0, 5), *range(6, 15), *range(16, 26)]


def test_top_k_and_reasons_are_configurable():
    probs, labels, occluded = episode()
    ranges = select_frames(probs, labels, occluded[:, 1],
                           SelectionConfig(top_k=1, context=0, reasons=("false_alarm", "occlusion")))
    assert [(r.reason, r.event_start, r.stop) for r in ranges] == [("false_alarm", 25, 26),
                                                                   ("occlusion", 20, 23)]
    assert select_frames(probs, labels, occluded, SelectionConfig(top_k=0)) == []
    assert frames_to_show([]).size == 0


def test_bad_arguments():
    probs, labels, occluded = episode()
    with pytest.raises(ValueError):
        select_frames(probs, labels[:, :2], occluded)
    with pytest.raises(ValueError):
        select_frames(probs, labels, occluded[:5])
    with pytest.raises(ValueError):
        SelectionConfig(reasons=("boring",))
    with pytest.raises(ValueError):
        SelectionConfig(context=-1)
