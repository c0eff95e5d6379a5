"""Run one job per input over a batch, with a progress bar; one failing input never stops the rest."""

from __future__ import annotations

import multiprocessing
from dataclasses import dataclass
from typing import Any, Callable, Iterable

from tqdm import tqdm


@dataclass
class BatchResult:
    results: list[tuple[Any, Any]]
    errors: list[tuple[Any, str]]


def _call(job: tuple[Callable, Any]) -> tuple[Any, Any, str | None]:
    function, item = job
    try:
        return item, function(item), None
    except Exception as error:  # reported per input at the end of the batch
        return item, None, f"{type(error).__name__}: {error}"


def run_batch(function: Callable[[Any], Any], items: Iterable[Any], workers: int = 1,
              description: str = "") -> BatchResult:
    """Apply `function` to every item (in `workers` processes when > 1), collecting errors."""
    items = list(items)
    jobs = [(function, item) for item in items]
    outcome = BatchResult(results=[], errors=[])
    progress = tqdm(total=len(jobs), desc=description, unit="file", disable=None)
    if workers > 1 and len(jobs) > 1:
        with multiprocessing.get_context("spawn").Pool(min(workers, len(jobs))) as pool:
            for item, result, error in pool.imap(_call, jobs):
                _collect(outcome, item, result, error, progress)
    else:
        for job in jobs:
            _collect(outcome, *_call(job), progress)
    progress.close()
    return outcome


def _collect(outcome: BatchResult, item, result, error, progress) -> None:
    if error is None:
        outcome.results.append((item, result))
    else:
        outcome.errors.append((item, error))
    progress.update(1)
