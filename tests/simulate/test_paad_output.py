"""The PAAD layout the tiny preset writes: names, list columns, labels, numbering, sidecar."""

import csv

import numpy as np

from data_tools.simulate.occlusion import OCCLUSION_CAUSES
from data_tools.simulate.session import MECHANISMS, TRUTH_COLUMNS


def read_rows(folder, split):
    with open(folder / f"{split}_set" / f"labeled_data_{split}.csv", newline="") as f:
        return list(csv.DictReader(f))


def parse(text):
    assert text.startswith("[") and text.endswith("]")
    return np.array([float(v) for v in text[1:-1].split(",")])


def test_layout_and_columns(tiny_paad):
    for split in ("train", "test"):
        folder = tiny_paad / f"{split}_set"
        assert (folder / f"images_{split}").is_dir()
        rows = read_rows(tiny_paad, split)
        assert list(rows[0]) == ["image_name", "lidar_scan", "pred_traj_x", "pred_traj_y", "label"]
        for row in rows[:20]:
            assert (folder / f"images_{split}" / row["image_name"]).exists()
            assert len(parse(row["lidar_scan"])) == 1081
            assert len(parse(row["pred_traj_x"])) == len(parse(row["pred_traj_y"])) == 9
            assert len(parse(row["label"])) == 10
        images = list((folder / f"images_{split}").iterdir())
        assert len(images) == len(rows)


def test_labels_follow_the_monotone_rule_and_runs_show_as_gaps(tiny_paad):
    rows = read_rows(tiny_paad, "train")
    numbers = np.array([int(r["image_name"].split(".")[0]) for r in rows])
    labels = np.array([parse(r["label"]) for r in rows]).astype(int)
    assert (np.diff(numbers) > 0).all()
    breaks = np.flatnonzero(np.diff(numbers) > 1)
    assert len(breaks) >= 1
    run_ends = np.concatenate([breaks, [len(rows) - 1]])
    failed_ends = [e for e in run_ends if labels[e].all()]
    assert failed_ends, "the tiny preset should contain a failure"
    starts = np.concatenate([[0], run_ends[:-1] + 1])
    for start, end in zip(starts, run_ends):
        run = labels[start:end + 1]
        f = len(run) - 1 if run[-1].all() else None
        for t in range(len(run)):
            expected = [int(f is not None and t + k >= f) for k in range(10)]
            assert list(run[t]) == expected
    # a failure frame is followed by a gap in the numbering (the manual reset)
    for end in failed_ends:
        assert end == len(rows) - 1 or numbers[end + 1] > numbers[end] + 1


def test_truth_sidecar_is_keyed_by_image_name(tiny_paad):
    rows = read_rows(tiny_paad, "test")
    with open(tiny_paad / "test_set" / "truth_test.csv", newline="") as f:
        truth = list(csv.DictReader(f))
    assert list(truth[0]) == ["image_name", *TRUTH_COLUMNS]
    assert [t["image_name"] for t in truth] == [r["image_name"] for r in rows]
    ratios = np.array([float(t["distance_ratio"]) for t in truth])
    assert 0.2 < ratios.mean() < 0.8
    for t, r in zip(truth, rows):
        if parse(r["label"]).max() > 0:
            assert t["failure_cause"] in ("collision", "hit_stalks", "left_row", "stuck")
            assert t["failure_mechanism"] in MECHANISMS
        if t["camera_occluded"] == "1":
            assert t["camera_occlusion_cause"] in OCCLUSION_CAUSES
