"""The paper's claims checked against this folder's tables (`DIR/summary.md`, `summary.csv`).

Reads the CSV tables the other recipes wrote (only the ones present) and states, claim by claim,
what the paper reports and whether it holds here, with the numbers it rests on.
"""

from __future__ import annotations

import csv
import operator
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from roar_lab.experiments.report import Table, write_tables
from roar_lab.experiments.workspace import Workspace

MEANINGFUL_CHANGE = 1e-3  # a score change smaller than this counts as no change


@dataclass(frozen=True)
class Claim:
    source: str  # the table the claim is checked on
    text: str
    check: Callable[[dict], tuple[bool, str]]  # rows by name -> (holds, the numbers)


def _greater(a: str, b: str, column: str, holds=operator.gt
             ) -> Callable[[dict], tuple[bool, str]]:
    def check(rows: dict) -> tuple[bool, str]:
        left, right = float(rows[a][column]), float(rows[b][column])
        return holds(left, right), f"{a} {left:.3f} vs {b} {right:.3f}"
    return check


def _lower(a: str, b: str, column: str) -> Callable[[dict], tuple[bool, str]]:
    return _greater(a, b, column, holds=operator.lt)


def _highest(name: str, column: str) -> Callable[[dict], tuple[bool, str]]:
    def check(rows: dict) -> tuple[bool, str]:
        values = {key: float(row[column]) for key, row in rows.items()}
        best = max(values, key=values.get)
        return best == name, f"highest: {best} {values[best]:.3f}; {name} {values[name]:.3f}"
    return check


def _fig5_rise(k: int) -> Callable[[dict], tuple[bool, str]]:
    def check(rows: dict) -> tuple[bool, str]:
        rise = {model: float(rows[str(k)][f"{model} mean score"]) - float(rows["0"][f"{model} mean score"])
                for model in ("PAAD", "ROAR")}
        return rise["ROAR"] < rise["PAAD"] - MEANINGFUL_CHANGE, (f"score rise from k=0 to k={k}: PAAD "
                                             f"{rise['PAAD']:+.3f}, ROAR {rise['ROAR']:+.3f}")
    return check


def _fig5_grows(rows: dict) -> tuple[bool, str]:
    ks = sorted(rows, key=int)
    first, last = float(rows[ks[0]]["ROAR mean score"]), float(rows[ks[-1]]["ROAR mean score"])
    return last > first + MEANINGFUL_CHANGE, f"ROAR mean score k={ks[0]}: {first:.3f}, k={ks[-1]}: {last:.3f}"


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
            holds, numbers = claim.check(rows)
        except (KeyError, ValueError) as error:
            holds, numbers = False, f"cannot check: {error}"
        table.add(claim.text, claim.source, "yes" if holds else "no", numbers)
    if missing:
        table.notes.append(f"Not checked (recipe not run in this folder): "
                           f"{', '.join(sorted(set(missing)))}.")
    return write_tables(workspace.root, "summary", [table], header=workspace.header("Summary"))
