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
"""

from __future__ import annotations

from dataclasses import dataclass
from statistics import NormalDist
from typing import Callable

import numpy as np

CONFIDENCE = 0.95
Statistic = Callable[[np.ndarray, np.ndarray], float]  # (labels, scores) of the drawn frames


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
    episodes = resamples.episodes.shape[1]
    per_run = [run.by_episode(episodes) for run in runs]
    values = np.empty((resamples.draws, len(runs)))
    for draw, drawn_episodes in enumerate(resamples.episodes):
        for position in np.unique(resamples.seeds[draw]):
            parts = per_run[position]
            labels = np.concatenate([parts[i][0] for i in drawn_episodes])
            scores = np.concatenate([parts[i][1] for i in drawn_episodes])
            values[draw, position] = statistics[position](labels, scores)
    return _mean_over_seeds(np.take_along_axis(values, resamples.seeds, axis=1))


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
    weights = np.stack([np.bincount(draw, minlength=count) for draw in resamples.episodes])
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
