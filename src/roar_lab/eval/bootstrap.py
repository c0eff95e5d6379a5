"""Bootstrap confidence intervals over test episodes and seeds, and paired differences.

A group of runs (a model over its seeds) is scored on one test split. Each bootstrap draw
resamples the test episodes (whole episodes, with replacement: frames of one episode are not
independent) and the seeds (with replacement), scores every drawn seed's run on the drawn
episodes and averages over the drawn seeds. Groups scored with the same ``Resamples`` share every
draw, so the difference of two groups' draws is paired by episode and by seed: its interval says
whether one model beats the other beyond what another test day or other seeds could change.

The same draws with the seeds or the episodes held fixed split that spread into its two sources,
so that it can be projected to other numbers of test episodes and seeds (``Spread``): how large a
test split and how many seeds a difference of a given size needs.

PR-AUC (``AveragePrecision``) and F1 at a fixed threshold (``F1AtThreshold``) are scored from
each draw's episode multiplicities rather than from its concatenated frames: F1 from per-episode
counts; PR-AUC from the run's pairs ranked once, each episode's count of pairs at or above every
group of tied scores that holds a positive times the multiplicities giving the precision there.
Both equal the score of the concatenated frames up to rounding; any other statistic is scored on
each draw's concatenated frames.
"""

from __future__ import annotations

from dataclasses import dataclass
from statistics import NormalDist
from typing import Callable

import numpy as np

from .metrics import average_precision, f1_score, flat_pairs

CONFIDENCE = 0.95
Statistic = Callable[[np.ndarray, np.ndarray], float]  # (labels, scores) of the drawn frames
BLOCK_ELEMENTS = 2 ** 19  # float64 elements of a count table or a block of draws (4 MiB)


@dataclass(frozen=True)
class AveragePrecision:
    """PR-AUC (``metrics.average_precision``), which ``bootstrap`` scores from episode weights."""

    def __call__(self, labels, scores) -> float:
        return average_precision(labels, scores)


@dataclass(frozen=True)
class F1AtThreshold:
    """F1 at ``threshold`` (``metrics.f1_score``), which ``bootstrap`` scores from episode
    weights."""

    threshold: float

    def __call__(self, labels, scores) -> float:
        return f1_score(labels, scores, self.threshold)


@dataclass(frozen=True)
class Resamples:
    """Bootstrap draws: episode indices (draws, episodes) and seed positions (draws, seeds)."""

    episodes: np.ndarray
    seeds: np.ndarray

    @property
    def draws(self) -> int:
        return len(self.episodes)


def draw_resamples(episodes: int, seeds: int, draws: int, seed: int = 0) -> Resamples:
    """``draws`` resamples of ``episodes`` test episodes and ``seeds`` seed positions."""
    if episodes < 1 or seeds < 1 or draws < 1:
        raise ValueError(f"bootstrap needs episodes, seeds and draws >= 1, got {episodes}, "
                         f"{seeds}, {draws}")
    rng = np.random.default_rng(seed)
    return Resamples(rng.integers(0, episodes, (draws, episodes)),
                     rng.integers(0, seeds, (draws, seeds)))


def every_seed(resamples: Resamples) -> Resamples:
    """The same episode draws with every seed once: the spread the test episodes alone make."""
    seeds = resamples.seeds.shape[1]
    return Resamples(resamples.episodes, np.tile(np.arange(seeds), (resamples.draws, 1)))


@dataclass(frozen=True)
class Spread:
    """The variance of a bootstrapped mean (or paired difference) from each source: the test
    episodes (``every_seed`` draws) and the seeds (``bootstrap_seeds`` draws), at the numbers of
    episodes and seeds it was drawn from. Each part is a variance of a mean, so it shrinks as
    1 / n; the bootstrap's plug-in variances are corrected by n / (n - 1)."""

    episode_variance: float
    seed_variance: float
    episodes: int
    seeds: int

    @classmethod
    def from_draws(cls, episode_draws: np.ndarray, seed_draws: np.ndarray, episodes: int,
                   seeds: int) -> "Spread":
        return cls(_unbiased(episode_draws, episodes), _unbiased(seed_draws, seeds), episodes,
                   seeds)

    def half_width(self, episodes: int | None = None, seeds: int | None = None,
                   confidence: float = CONFIDENCE) -> float:
        """The projected half-width of the interval at ``episodes`` test episodes and ``seeds``
        seeds (default: today's), by the normal approximation."""
        episodes, seeds = episodes or self.episodes, seeds or self.seeds
        variance = (self.episode_variance * self.episodes / episodes
                    + self.seed_variance * self.seeds / seeds)
        return _z(confidence) * float(np.sqrt(variance))

    def parts(self, confidence: float = CONFIDENCE) -> tuple[float, float]:
        """The half-widths the test episodes alone and the seeds alone give today."""
        z = _z(confidence)
        return z * float(np.sqrt(self.episode_variance)), z * float(np.sqrt(self.seed_variance))

    def episodes_needed(self, half_width: float, seeds: int, confidence: float = CONFIDENCE
                        ) -> float:
        """Test episodes at which the projected half-width with ``seeds`` seeds is
        ``half_width``; inf where the seeds' part alone is wider."""
        budget = (half_width / _z(confidence)) ** 2 - self.seed_variance * self.seeds / seeds
        if budget <= 0:
            return float("inf")
        return float(np.ceil(self.episode_variance * self.episodes / budget))


def _unbiased(draws: np.ndarray, count: int) -> float:
    variance = float(np.nanvar(np.asarray(draws, dtype=float)))
    return variance * count / (count - 1) if count > 1 else float("nan")


def _z(confidence: float) -> float:
    return NormalDist().inv_cdf(0.5 + confidence / 2)


@dataclass(frozen=True)
class RunScores:
    """One run's test labels and scores, and which episode each frame belongs to."""

    labels: np.ndarray  # (frames, ...) binary
    scores: np.ndarray  # (frames, ...) like labels
    episode: np.ndarray  # (frames,) episode index, 0 .. episodes - 1

    def by_episode(self, episodes: int) -> list[tuple[np.ndarray, np.ndarray]]:
        order = np.argsort(self.episode, kind="stable")
        bounds = np.searchsorted(self.episode[order], np.arange(episodes + 1))
        return [(self.labels[order[a:b]], self.scores[order[a:b]])
                for a, b in zip(bounds[:-1], bounds[1:])]


def bootstrap(runs: list[RunScores], statistics: list[Statistic], resamples: Resamples
              ) -> np.ndarray:
    """(draws,) mean over the drawn seeds of each drawn run's statistic on the drawn episodes.

    ``runs`` are in seed order (the seed positions index them), ``statistics[i]`` scores run i
    (e.g. F1 at that run's own threshold).
    """
    if len(runs) != resamples.seeds.shape[1] or len(statistics) != len(runs):
        raise ValueError(f"{len(runs)} runs and {len(statistics)} statistics for resamples of "
                         f"{resamples.seeds.shape[1]} seeds")
    weights = _multiplicities(resamples)
    values = np.column_stack([_run_draws(run, statistic, resamples, weights, position)
                              for position, (run, statistic) in enumerate(zip(runs, statistics))])
    return _mean_over_seeds(np.take_along_axis(values, resamples.seeds, axis=1))


def _multiplicities(resamples: Resamples) -> np.ndarray:
    """(draws, episodes) how many times each draw holds each episode."""
    draws, episodes = resamples.episodes.shape
    cells = resamples.episodes + episodes * np.arange(draws)[:, None]
    counts = np.bincount(cells.reshape(-1), minlength=draws * episodes)
    return counts.reshape(draws, episodes).astype(float)


def _run_draws(run: RunScores, statistic: Statistic, resamples: Resamples, weights: np.ndarray,
               position: int) -> np.ndarray:
    """(draws,) the run's statistic on each draw's episodes: from the episodes' ``weights`` where
    the statistic allows, else on the concatenated frames of the draws that hold ``position``."""
    if isinstance(statistic, F1AtThreshold):
        return _weighted_f1(run, statistic.threshold, weights)
    if isinstance(statistic, AveragePrecision) and _finite_scores(run):
        return _weighted_average_precision(run, weights)
    return _concatenated_draws(run, statistic, resamples, position)


def _finite_scores(run: RunScores) -> bool:
    """Whether every score is finite: ``average_precision`` does not group tied infinite or NaN
    scores (their difference is NaN), so only finite ones are scored from weights."""
    return bool(np.isfinite(flat_pairs(run.labels, run.scores)[1]).all())


def _concatenated_draws(run: RunScores, statistic: Statistic, resamples: Resamples,
                        position: int) -> np.ndarray:
    """(draws,) the statistic on each draw's concatenated frames; NaN where the draw leaves the
    run's seed ``position`` out."""
    parts = run.by_episode(resamples.episodes.shape[1])
    values = np.full(resamples.draws, np.nan)
    for draw in np.flatnonzero((resamples.seeds == position).any(axis=1)):
        drawn = resamples.episodes[draw]
        values[draw] = statistic(np.concatenate([parts[i][0] for i in drawn]),
                                 np.concatenate([parts[i][1] for i in drawn]))
    return values


def _pairs(run: RunScores, episodes: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The run's flattened (label, score) pairs and each pair's episode, without the pairs of
    episodes outside 0 .. episodes - 1 (no draw holds them)."""
    labels, scores = flat_pairs(run.labels, run.scores)
    episode = np.repeat(run.episode, labels.size // max(len(run.episode), 1))
    kept = (episode >= 0) & (episode < episodes)
    return labels[kept], scores[kept], episode[kept]


def _weighted_f1(run: RunScores, threshold: float, weights: np.ndarray) -> np.ndarray:
    """(draws,) ``f1_score`` at ``threshold`` of each draw, ``weights`` (draws, episodes) times
    each episode."""
    labels, scores, episode = _pairs(run, weights.shape[1])
    predicted = scores >= threshold
    per_episode = np.stack([np.bincount(episode, flags, weights.shape[1])
                            for flags in (predicted & labels, predicted, labels)], axis=1)
    true_positives, predicted_positives, positives = (weights @ per_episode).T
    denominator = predicted_positives + positives
    return np.divide(2 * true_positives, denominator, out=np.zeros(len(weights)),
                     where=denominator > 0)


def _weighted_average_precision(run: RunScores, weights: np.ndarray) -> np.ndarray:
    """(draws,) ``average_precision`` of each draw, ``weights`` (draws, episodes) times each
    episode: over the groups of tied scores that hold a positive, the sum of the new positives
    times the precision, over all positives (NaN without a positive)."""
    draws = len(weights)
    sums, positives = np.zeros(draws), np.zeros(draws)
    for pair_table, positive_episode, group_starts in _group_chunks(run, weights.shape[1]):
        step = max(1, BLOCK_ELEMENTS // positive_episode.size)
        for start in range(0, draws, step):
            rows = slice(start, start + step)
            sums[rows], positives[rows] = _add_precisions(
                weights[rows], pair_table, positive_episode, group_starts, sums[rows],
                positives[rows])
    return np.divide(sums, positives, out=np.full(draws, np.nan), where=positives > 0)


def _add_precisions(weights: np.ndarray, pair_table: np.ndarray, positive_episode: np.ndarray,
                    group_starts: np.ndarray, sums: np.ndarray, positives: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Each draw's ``sums`` plus its new positives times precision at a chunk of groups, and its
    positives up to the chunk's last group (``positives``: up to the group before the chunk)."""
    new = np.add.reduceat(weights[:, positive_episode], group_starts, axis=1)
    true_positives = np.cumsum(new, axis=1)
    true_positives += positives[:, None]
    predicted = weights @ pair_table
    # a draw with no pair at or above a group has no new positive there: the term stays 0
    precision = np.divide(true_positives, np.maximum(predicted, 1, out=predicted), out=predicted)
    return sums + np.einsum("dg,dg->d", new, precision), true_positives[:, -1]


def _group_chunks(run: RunScores, episodes: int):
    """Per chunk of the run's groups of tied scores that hold a positive (highest first): each
    episode's pairs scored at or above each group (episodes, groups), the episodes of the chunk's
    positive pairs and where each group's positive pairs start among them."""
    labels, scores, episode = _ranked_pairs(run, episodes)
    positive = np.flatnonzero(labels)
    tied_ends = np.r_[np.flatnonzero(np.diff(scores)), scores.size - 1]
    held, positive_group = np.unique(np.searchsorted(tied_ends, positive), return_inverse=True)
    group = np.searchsorted(tied_ends[held], np.arange(scores.size))  # first group counting it
    width = max(1, BLOCK_ELEMENTS // episodes)
    pairs_before = np.zeros(episodes)
    for first in range(0, held.size, width):
        last = min(first + width, held.size)
        start, stop = np.searchsorted(group, [first, last])
        pair_table = _running_counts(episode[start:stop], group[start:stop] - first, episodes,
                                     last - first, pairs_before)
        pairs_before = pair_table[:, -1]
        low, high = np.searchsorted(positive_group, [first, last])
        starts = np.flatnonzero(np.diff(positive_group[low:high], prepend=first - 1))
        yield pair_table, episode[positive[low:high]], starts


def _ranked_pairs(run: RunScores, episodes: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``_pairs``, highest score first."""
    labels, scores, episode = _pairs(run, episodes)
    order = np.argsort(-scores, kind="stable")
    return labels[order], scores[order], episode[order]


def _running_counts(episode: np.ndarray, group: np.ndarray, episodes: int, groups: int,
                    before: np.ndarray) -> np.ndarray:
    """(episodes, groups) ``before`` plus each episode's pairs in the groups up to each."""
    table = np.bincount(episode * groups + group, minlength=episodes * groups)
    return table.reshape(episodes, groups).cumsum(axis=1, dtype=float) + before[:, None]


def bootstrap_seeds(runs: list[RunScores], statistics: list[Statistic], resamples: Resamples
                    ) -> np.ndarray:
    """(draws,) like ``bootstrap`` with every test episode kept: each run is scored once on the
    whole test split and only the seeds are resampled (the spread the seeds alone make)."""
    whole = np.array([statistic(run.labels, run.scores)
                      for run, statistic in zip(runs, statistics)])
    return _mean_over_seeds(whole[resamples.seeds])


def bootstrap_rates(flags: list[np.ndarray], episodes: list[np.ndarray], resamples: Resamples
                    ) -> np.ndarray:
    """(draws,) like ``bootstrap`` for a rate: the share of set ``flags[i]`` (run i's frames or
    clips, from episodes ``episodes[i]``) over the drawn episodes, averaged over the drawn seeds."""
    if len(flags) != resamples.seeds.shape[1] or len(episodes) != len(flags):
        raise ValueError(f"{len(flags)} runs for resamples of {resamples.seeds.shape[1]} seeds")
    count = resamples.episodes.shape[1]
    weights = _multiplicities(resamples)
    hits = np.stack([np.bincount(e, weights=np.asarray(f, dtype=float), minlength=count)
                     for f, e in zip(flags, episodes)])
    totals = np.stack([np.bincount(e, minlength=count) for e in episodes]).astype(float)
    with np.errstate(invalid="ignore", divide="ignore"):
        rates = (weights @ hits.T) / (weights @ totals.T)  # (draws, runs)
    return _mean_over_seeds(np.take_along_axis(rates, resamples.seeds, axis=1))


def _mean_over_seeds(values: np.ndarray) -> np.ndarray:
    """Row means over the finite values (NaN where a row has none)."""
    finite = np.isfinite(values)
    sums = np.where(finite, values, 0.0).sum(axis=1)
    counts = finite.sum(axis=1)
    return np.divide(sums, counts, out=np.full(len(values), np.nan), where=counts > 0)


def interval(draws: np.ndarray, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """The percentile interval of bootstrap draws (NaN draws ignored)."""
    finite = np.asarray(draws, dtype=float)
    finite = finite[np.isfinite(finite)]
    if finite.size == 0:
        return float("nan"), float("nan")
    tail = (1.0 - confidence) / 2 * 100
    low, high = np.percentile(finite, [tail, 100 - tail])
    return float(low), float(high)


def compare(first: np.ndarray, second: np.ndarray, confidence: float = CONFIDENCE
            ) -> tuple[str, float, tuple[float, float]]:
    """("higher" | "lower" | "not resolved", mean difference, its interval) of first - second,
    paired draw by draw."""
    difference = np.asarray(first, dtype=float) - np.asarray(second, dtype=float)
    low, high = interval(difference, confidence)
    verdict = "higher" if low > 0 else "lower" if high < 0 else "not resolved"
    return verdict, float(np.nanmean(difference)), (low, high)


def format_interval(low: float, high: float, digits: int = 3) -> str:
    if not (np.isfinite(low) and np.isfinite(high)):
        return "n/a"
    return f"[{low:.{digits}f}, {high:.{digits}f}]"
