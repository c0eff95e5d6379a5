"""The paper's claims checked against this folder's tables (`DIR/summary.md`, `summary.csv`).

Reads the CSV tables the other recipes wrote (only the ones present) and states, claim by claim,
what the paper reports and whether it holds here, with the numbers it rests on. Where a table
saved bootstrap draws (`NAME_bootstrap.npz`: Tables I and III, the occlusion table), two rows are
compared draw by draw, paired by test episode and seed: a claim `holds` or `does not hold` when
the 95 % interval of the difference excludes 0, and is `not resolved` when it contains 0. Other
claims (timings, Fig. 5) compare the table's numbers. A second table says how small a paired
difference of mean test PR-AUC the runs resolve: the half-widths of those intervals over every
pair of rows of Tables I and III (`DIR/resolution.md`, `resolution.csv`).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from itertools import combinations
from pathlib import Path
from typing import Callable

import numpy as np

from roar_lab.eval.bootstrap import compare, format_interval, interval
from roar_lab.experiments.reference_runs import NAME as REFERENCE_NAME
from roar_lab.experiments.report import Table, read_draws, write_tables
from roar_lab.experiments.workspace import Workspace

MEANINGFUL_CHANGE = 1e-3  # a score change smaller than this counts as no change
HOLDS, FAILS, UNRESOLVED = "holds", "does not hold", "not resolved"
RESOLUTION_TABLES, RESOLUTION_COLUMN = ("table1", "table3"), "Average PR-AUC"
Check = Callable[[dict, dict], tuple[str, str]]  # (rows by name, draws by "row|column")


@dataclass(frozen=True)
class Claim:
    source: str  # the table the claim is checked on
    text: str
    check: Check  # -> (verdict, the numbers)


def _verdict(holds: bool) -> str:
    return HOLDS if holds else FAILS


def _paired(a: str, b: str, column: str, draws: dict, sign: int) -> tuple[str, str] | None:
    """The verdict on "a is higher (sign 1) / lower (sign -1) than b" from paired draws."""
    first, second = draws.get(f"{a}|{column}"), draws.get(f"{b}|{column}")
    if first is None or second is None:
        return None
    direction, difference, (low, high) = compare(first, second)
    wanted = "higher" if sign > 0 else "lower"
    verdict = UNRESOLVED if direction == "not resolved" else _verdict(direction == wanted)
    return verdict, f"difference {difference:+.3f}, 95% CI {format_interval(low, high)}"


def _greater(a: str, b: str, column: str, sign: int = 1) -> Check:
    def check(rows: dict, draws: dict) -> tuple[str, str]:
        left, right = float(rows[a][column]), float(rows[b][column])
        numbers = f"{a} {left:.3f} vs {b} {right:.3f}"
        paired = _paired(a, b, column, draws, sign)
        if paired is not None:
            return paired[0], f"{numbers}; {paired[1]}"
        return _verdict(sign * (left - right) > 0), numbers
    return check


def _lower(a: str, b: str, column: str) -> Check:
    return _greater(a, b, column, sign=-1)


def _highest(name: str, column: str) -> Check:
    """The verdict on "name is highest of the table's models" (the reference learner's row is
    a yardstick, not one of the paper's models)."""
    def check(rows: dict, draws: dict) -> tuple[str, str]:
        values = {key: float(row[column]) for key, row in rows.items() if key != REFERENCE_NAME}
        best = max(values, key=values.get)
        numbers = f"highest: {best} {values[best]:.3f}; {name} {values[name]:.3f}"
        verdicts = [_paired(name, other, column, draws, 1) for other in values if other != name]
        if not verdicts or any(v is None for v in verdicts):
            return _verdict(best == name), numbers
        if any(verdict == FAILS for verdict, _ in verdicts):
            return FAILS, f"{numbers} (beaten beyond the interval)"
        if all(verdict == HOLDS for verdict, _ in verdicts):
            return HOLDS, f"{numbers} (every difference resolved)"
        return UNRESOLVED, f"{numbers} (some differences within the interval)"
    return check


def _fig5_rise(k: int) -> Check:
    def check(rows: dict, draws: dict) -> tuple[str, str]:
        rise = {model: float(rows[str(k)][f"{model} mean score"]) - float(rows["0"][f"{model} mean score"])
                for model in ("PAAD", "ROAR")}
        return _verdict(rise["ROAR"] < rise["PAAD"] - MEANINGFUL_CHANGE), (
            f"score rise from k=0 to k={k}: PAAD {rise['PAAD']:+.3f}, ROAR {rise['ROAR']:+.3f}")
    return check


def _fig5_grows(rows: dict, draws: dict) -> tuple[str, str]:
    ks = sorted(rows, key=int)
    first, last = float(rows[ks[0]]["ROAR mean score"]), float(rows[ks[-1]]["ROAR mean score"])
    return _verdict(last > first + MEANINGFUL_CHANGE), (
        f"ROAR mean score k={ks[0]}: {first:.3f}, k={ks[-1]}: {last:.3f}")


CLAIMS = (
    Claim("table1", "ROAR has the highest average PR-AUC of the six models",
          _highest("ROAR", "Average PR-AUC")),
    Claim("table1", "ROAR beats PAAD on average PR-AUC", _greater("ROAR", "PAAD", "Average PR-AUC")),
    Claim("table1", "ROAR beats PAAD on average F1", _greater("ROAR", "PAAD", "Average F1")),
    Claim("table1", "IO-ROAR beats CNN-LSTM (image only) on average PR-AUC",
          _greater("IO-ROAR", "CNN-LSTM", "Average PR-AUC")),
    Claim("table1", "IO-ROAR beats the multi-modal NMFNet on average PR-AUC",
          _greater("IO-ROAR", "NMFNet", "Average PR-AUC")),
    Claim("table3", "ROAR beats No State on average PR-AUC",
          _greater("ROAR", "No State", "Average PR-AUC")),
    Claim("table3", "ROAR beats No Occlusion on average PR-AUC",
          _greater("ROAR", "No Occlusion", "Average PR-AUC")),
    Claim("table3", "ROAR beats Fixed Occlusion on average PR-AUC",
          _greater("ROAR", "Fixed Occlusion", "Average PR-AUC")),
    Claim("table3", "The best ROAR seed has the highest best-seed PR-AUC of the ablations",
          _highest("ROAR", "Best PR-AUC")),
    Claim("table2", "Graph Fusion is slower than ROAR",
          _greater("Graph Fusion", "ROAR", "Inference time (ms)")),
    Claim("fig5", "Brief total occlusion (k=3) raises PAAD's score more than ROAR's", _fig5_rise(3)),
    Claim("fig5", "ROAR's score grows as the occlusion lengthens", _fig5_grows),
    Claim("occlusion", "ROAR raises fewer false alarms than PAAD on real total occlusions",
          _lower("ROAR", "PAAD", "FA real occlusion")),
    Claim("occlusion", "ROAR raises fewer false alarms than PAAD with 3 occluded frames",
          _lower("ROAR", "PAAD", "FA k=3")),
)


def read_rows(path: Path, key: str) -> dict[str, dict]:
    with open(path) as handle:
        return {row[key]: row for row in csv.DictReader(handle)}


def run(workspace: Workspace) -> list[Path]:
    table = Table("The paper's claims, checked on this folder's results",
                  ["Claim", "Checked on", "Holds here", "Numbers"])
    missing = []
    for claim in CLAIMS:
        path = workspace.root / f"{claim.source}.csv"
        if not path.exists():
            missing.append(claim.source)
            continue
        rows = read_rows(path, "k" if claim.source == "fig5" else "Model")
        try:
            verdict, numbers = claim.check(rows, read_draws(workspace.root, claim.source))
        except (KeyError, ValueError) as error:
            verdict, numbers = UNRESOLVED, f"cannot check: {error}"
        table.add(claim.text, claim.source, verdict, numbers)
    table.notes.append("Holds / does not hold: where the table has bootstrap draws, the 95 % "
                       "interval of the paired difference excludes 0; not resolved: it contains 0.")
    if missing:
        table.notes.append(f"Not checked (recipe not run in this folder): "
                           f"{', '.join(sorted(set(missing)))}.")
    written = write_tables(workspace.root, "summary", [table], header=workspace.header("Summary"))
    resolution = resolution_table(workspace.root)
    if resolution.rows:
        written += write_tables(workspace.root, "resolution", [resolution],
                                header=workspace.header("Resolution"))
    return written


def resolution_table(root: Path) -> Table:
    """Half-widths of the 95 % intervals of the paired differences between every two rows' mean
    test PR-AUC, per table with bootstrap draws: a difference larger than its half-width is
    resolved."""
    table = Table("The paired difference of mean test PR-AUC these runs resolve",
                  ["Table", "Pairs", "Smallest half-width", "Median half-width",
                   "Largest half-width"])
    for name in RESOLUTION_TABLES:
        draws = {key.split("|")[0]: values for key, values in read_draws(root, name).items()
                 if key.endswith(f"|{RESOLUTION_COLUMN}")}
        widths = [_half_width(draws[a] - draws[b]) for a, b in combinations(sorted(draws), 2)]
        if widths:
            table.add(name, len(widths), float(np.min(widths)), float(np.median(widths)),
                      float(np.max(widths)))
    table.notes.append("Half-width of the 95 % bootstrap interval of a paired difference (draw "
                       "by draw, paired by test episode and seed): two rows whose means differ "
                       "by more than it are told apart (the claims above say holds or does not "
                       "hold); a smaller difference is not resolved.")
    return table


def _half_width(draws: np.ndarray) -> float:
    low, high = interval(draws)
    return (high - low) / 2
