import numpy as np
import pytest

from data_tools.simulate.labels import anomalous_count, failure_labels


@pytest.mark.parametrize("length", [1, 3, 10, 25])
def test_monotone_rule(length):
    labels = failure_labels(length, True, 10)
    f = length - 1
    for t in range(length):
        for k in range(10):
            assert labels[t, k] == (t + k >= f)
    assert labels[-1].all()
    assert (np.diff(labels.astype(int), axis=1) >= 0).all()  # monotone along the horizon


def test_runs_without_failure_have_no_positives():
    assert failure_labels(30, False, 10).sum() == 0


def test_anomalous_count():
    assert anomalous_count([30, 4, 12], [True, True, False], 10) == 14
