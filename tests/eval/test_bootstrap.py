"""Bootstrap intervals over episodes and seeds, and paired comparisons."""

from functools import partial

import numpy as np
import pytest

from roar_lab.eval import bootstrap as bootstrap_module
from roar_lab.eval.bootstrap import (AveragePrecision, F1AtThreshold, RunScores, Spread,
                                     bootstrap, bootstrap_rates, bootstrap_seeds, compare,
                                     draw_resamples, every_seed, format_interval, interval)
from roar_lab.eval.metrics import average_precision, f1_score

EPISODES, FRAMES = 30, 40


def make_run(rng, skill: float, labels=None, noise=None) -> RunScores:
    """Scores that rank the positive frames higher the more `skill`."""
    if labels is None:
        labels = (rng.random((EPISODES * FRAMES, 2)) < 0.1).astype(np.uint8)
    if noise is None:
        noise = rng.normal(size=labels.shape)
    episode = np.repeat(np.arange(EPISODES), FRAMES)
    return RunScores(labels, skill * labels + noise, episode)


def test_draws_are_seeded_and_cover_the_estimate():
    rng = np.random.default_rng(0)
    runs = [make_run(rng, 1.0) for _ in range(3)]
    first = bootstrap(runs, [average_precision] * 3, draw_resamples(EPISODES, 3, 200, seed=4))
    again = bootstrap(runs, [average_precision] * 3, draw_resamples(EPISODES, 3, 200, seed=4))
    np.testing.assert_array_equal(first, again)
    low, high = interval(first)
    estimate = np.mean([average_precision(r.labels, r.scores) for r in runs])
    assert low < estimate < high and high - low < 0.3


def test_a_better_model_is_resolved_and_a_copy_is_not():
    rng = np.random.default_rng(1)
    resamples = draw_resamples(EPISODES, 3, 300, seed=0)
    weak = [make_run(rng, 0.5) for _ in range(3)]
    strong = [make_run(rng, 2.5, labels=run.labels) for run in weak]
    weak_draws = bootstrap(weak, [average_precision] * 3, resamples)
    strong_draws = bootstrap(strong, [average_precision] * 3, resamples)
    verdict, difference, (low, high) = compare(strong_draws, weak_draws)
    assert verdict == "higher" and low > 0 and difference > 0.2
    assert compare(weak_draws, strong_draws)[0] == "lower"
    assert compare(weak_draws, weak_draws.copy())[0] == "not resolved"


def test_pairing_resolves_a_small_consistent_gain_that_the_intervals_alone_do_not():
    rng = np.random.default_rng(2)
    resamples = draw_resamples(EPISODES, 3, 300, seed=0)
    base = [make_run(rng, 1.0) for _ in range(3)]
    better = [make_run(rng, 1.08, labels=run.labels, noise=run.scores - run.labels)
              for run in base]
    base_draws = bootstrap(base, [average_precision] * 3, resamples)
    better_draws = bootstrap(better, [average_precision] * 3, resamples)
    assert interval(better_draws)[0] < interval(base_draws)[1]  # the intervals overlap
    assert compare(better_draws, base_draws)[0] == "higher"


def test_each_run_uses_its_own_statistic_and_mismatches_are_refused():
    rng = np.random.default_rng(3)
    runs = [make_run(rng, 1.0) for _ in range(2)]
    resamples = draw_resamples(EPISODES, 2, 50)
    constant = bootstrap(runs, [lambda labels, scores: 1.0, lambda labels, scores: 0.0],
                         resamples)
    assert np.all((constant >= 0) & (constant <= 1)) and 0 < constant.mean() < 1
    with pytest.raises(ValueError, match="3 runs"):
        bootstrap(runs + runs[:1], [average_precision] * 3, resamples)
    with pytest.raises(ValueError, match=">= 1"):
        draw_resamples(0, 3, 10)
    assert format_interval(0.1234, 0.5) == "[0.123, 0.500]"
    assert format_interval(float("nan"), 0.5) == "n/a"


def test_rates_resample_whole_episodes_and_skip_empty_ones():
    episodes = np.repeat(np.arange(4), 5)
    flags = [np.r_[np.ones(5), np.zeros(15)], np.r_[np.ones(10), np.zeros(10)]]
    resamples = draw_resamples(4, 2, 500, seed=1)
    draws = bootstrap_rates(flags, [episodes, episodes], resamples)
    assert draws.shape == (500,) and np.all((draws >= 0) & (draws <= 1))
    assert abs(draws.mean() - 0.375) < 0.05  # the mean of the two runs' rates, 0.25 and 0.5
    one_episode = draw_resamples(4, 2, 1)
    one_episode.episodes[:] = 0  # every drawn episode is episode 0: both runs' flags all set
    np.testing.assert_allclose(bootstrap_rates(flags, [episodes, episodes], one_episode), [1.0])
    empty = bootstrap_rates([np.zeros(0)] * 2, [np.zeros(0, int)] * 2, resamples)
    assert np.isnan(empty).all()


def test_the_spread_splits_into_episodes_and_seeds_and_projects_to_other_sizes():
    rng = np.random.default_rng(5)
    labels = (rng.random((EPISODES * FRAMES, 2)) < 0.1).astype(np.uint8)
    same_noise = rng.normal(size=labels.shape)
    copies = [make_run(rng, 1.0, labels=labels, noise=same_noise) for _ in range(3)]
    resamples = draw_resamples(EPISODES, 3, 300, seed=0)
    statistics = [average_precision] * 3
    episode_draws = bootstrap(copies, statistics, every_seed(resamples))
    seed_draws = bootstrap_seeds(copies, statistics, resamples)
    assert np.ptp(seed_draws) == pytest.approx(0.0, abs=1e-12)  # identical seeds: no seed part
    spread = Spread.from_draws(episode_draws, seed_draws, EPISODES, 3)
    episodes_part, seeds_part = spread.parts()
    assert episodes_part > 0.01 and seeds_part == pytest.approx(0.0, abs=1e-9)
    assert spread.half_width(episodes=4 * EPISODES) == pytest.approx(spread.half_width() / 2)
    needed = spread.episodes_needed(spread.half_width() / 2, seeds=3)
    assert needed == pytest.approx(4 * EPISODES, abs=1)


def test_more_episodes_cannot_narrow_the_seeds_part():
    spread = Spread(episode_variance=1e-4, seed_variance=4e-4, episodes=24, seeds=3)
    assert spread.parts()[1] == pytest.approx(1.96 * 0.02, rel=1e-3)
    assert spread.episodes_needed(0.03, seeds=3) == float("inf")
    assert spread.half_width(seeds=12) < spread.half_width()
    assert np.isfinite(spread.episodes_needed(0.03, seeds=12))
    assert np.isnan(Spread.from_draws(np.ones(5), np.ones(5), 24, 1).seed_variance)


AWKWARD_EPISODES = 14
NO_POSITIVES = [0, 1, 2]  # episodes without a positive pair; episode 3 has no frame at all


def awkward_runs(rng, seeds: int, steps: tuple = (3,)) -> list[RunScores]:
    """Runs of episodes of unequal length (one empty), some without positives, frames stored out
    of episode order, uint8 labels and float32 scores with many ties."""
    lengths = rng.integers(1, 12, AWKWARD_EPISODES)
    lengths[3] = 0
    episode = rng.permutation(np.repeat(np.arange(AWKWARD_EPISODES), lengths))
    labels = (rng.random((episode.size, *steps)) < 0.25).astype(np.uint8)
    labels[np.isin(episode, NO_POSITIVES)] = 0
    return [RunScores(labels, (rng.integers(0, 7, labels.shape) / 6).astype(np.float32), episode)
            for _ in range(seeds)]


def awkward_resamples(seeds: int, draws: int = 200):
    """Draws of the awkward episodes; the first holds only episodes without a positive."""
    resamples = draw_resamples(AWKWARD_EPISODES, seeds, draws, seed=3)
    resamples.episodes[0] = np.resize(NO_POSITIVES + [3], AWKWARD_EPISODES)
    return resamples


def assert_same_draws(fast: np.ndarray, generic: np.ndarray) -> None:
    np.testing.assert_array_equal(np.isnan(fast), np.isnan(generic))
    np.testing.assert_allclose(fast, generic, rtol=0, atol=1e-12)


def test_the_statistics_score_as_the_metrics_do():
    runs = awkward_runs(np.random.default_rng(6), 1)
    labels, scores = runs[0].labels, runs[0].scores
    assert AveragePrecision()(labels, scores) == average_precision(labels, scores)
    assert F1AtThreshold(0.5)(labels, scores) == f1_score(labels, scores, threshold=0.5)
    assert F1AtThreshold(0.5) == F1AtThreshold(0.5) and hash(AveragePrecision())


@pytest.mark.parametrize("seeds, steps", [(1, (3,)), (3, (3,)), (4, ())])
def test_average_precision_from_weights_is_that_of_the_concatenated_frames(seeds, steps):
    runs = awkward_runs(np.random.default_rng(seeds), seeds, steps)
    resamples = awkward_resamples(seeds)
    for draws in (resamples, every_seed(resamples)):
        generic = bootstrap(runs, [average_precision] * seeds, draws)
        assert_same_draws(bootstrap(runs, [AveragePrecision()] * seeds, draws), generic)
    assert np.isnan(generic[0]) and np.isfinite(generic[1:]).all()


@pytest.mark.parametrize("seeds", [1, 3])
def test_f1_from_weights_is_that_of_the_concatenated_frames(seeds):
    runs = awkward_runs(np.random.default_rng(10 + seeds), seeds)
    resamples = awkward_resamples(seeds)
    thresholds = [0.5, 1 / 3, 0.9][:seeds]  # 1 / 3 ties with scores 2 / 6
    generic = bootstrap(runs, [partial(f1_score, threshold=t) for t in thresholds], resamples)
    fast = bootstrap(runs, [F1AtThreshold(t) for t in thresholds], resamples)
    assert_same_draws(fast, generic)
    assert fast[0] == 0.0


def test_weights_in_small_blocks_give_the_same_draws(monkeypatch):
    runs = awkward_runs(np.random.default_rng(7), 3)
    resamples = awkward_resamples(3)
    whole = bootstrap(runs, [AveragePrecision()] * 3, resamples)
    monkeypatch.setattr(bootstrap_module, "BLOCK_ELEMENTS", 20)
    assert_same_draws(bootstrap(runs, [AveragePrecision()] * 3, resamples), whole)


@pytest.mark.filterwarnings("ignore:invalid value encountered in subtract")
def test_infinite_or_nan_scores_are_scored_on_the_concatenated_frames():
    run = awkward_runs(np.random.default_rng(8), 1)[0]
    scores = run.scores.copy()
    scores.reshape(-1)[:8] = [np.inf, np.inf, np.inf, -np.inf, -np.inf, np.nan, np.nan, np.nan]
    runs = [RunScores(run.labels, scores, run.episode)]
    resamples = awkward_resamples(1)
    np.testing.assert_array_equal(bootstrap(runs, [AveragePrecision()], resamples),
                                  bootstrap(runs, [average_precision], resamples))


def test_mixed_statistics_and_seed_draws_take_the_statistic_objects():
    runs = awkward_runs(np.random.default_rng(9), 2)
    resamples = awkward_resamples(2)
    generic = bootstrap(runs, [average_precision, lambda labels, scores: 0.5], resamples)
    mixed = bootstrap(runs, [AveragePrecision(), lambda labels, scores: 0.5], resamples)
    assert_same_draws(mixed, generic)
    np.testing.assert_array_equal(bootstrap_seeds(runs, [F1AtThreshold(0.5)] * 2, resamples),
                                  bootstrap_seeds(runs, [partial(f1_score, threshold=0.5)] * 2,
                                                  resamples))
