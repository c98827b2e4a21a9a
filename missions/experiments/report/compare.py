"""Ours beside the paper: per-condition values, ratios, disagreements, orderings.

Pure functions of an experiment's table (``missions.experiments.tables.aggregate``)
and its spec; the report only formats what these return.
"""

from __future__ import annotations

import fnmatch
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from missions.experiments.spec import Claim, ExperimentSpec

__all__ = [
    "FACTOR",
    "ClaimCheck",
    "Disagreement",
    "check_claims",
    "disagreements",
    "paper_value",
]

FACTOR = 2.0
"""Ours and the paper's disagree when either is more than this times the other."""


def paper_value(spec: ExperimentSpec, label: str, metric: str) -> float | None:
    """The paper's value of ``metric`` for condition ``label`` (first match), if any."""
    for pv in spec.paper:
        if pv.matches(label):
            for name, value in pv.values:
                if name == metric:
                    return value
    return None


@dataclass(frozen=True)
class Disagreement:
    """Ours is more than :data:`FACTOR` from the paper's value."""

    condition: str
    metric: str
    ours: float
    paper: float
    why: str

    @property
    def ratio(self) -> float:
        return self.ours / self.paper if self.paper else math.inf

    def sentence(self) -> str:
        return (
            f"{self.condition}: {self.metric} is {self.ours:.4g} against the paper's "
            f"{self.paper:.4g} (×{self.ratio:.2g}). {self.why or 'Not explained yet.'}"
        )


def _why(spec: ExperimentSpec, label: str, metric: str) -> str:
    for w in spec.why:
        if w.metric == metric and fnmatch.fnmatchcase(label, w.condition):
            return w.text
    return ""


def disagreements(spec: ExperimentSpec, table: Sequence[dict[str, Any]]) -> list[Disagreement]:
    """Every (condition, metric) of the report where ours and the paper's differ by
    more than :data:`FACTOR`."""
    out = []
    for entry in table:
        for metric in spec.metrics:
            paper = paper_value(spec, entry["condition"], metric)
            ours = entry.get(metric, math.nan)
            if paper is None or math.isnan(ours) or paper <= 0 or ours <= 0:
                continue
            if max(ours / paper, paper / ours) > FACTOR:
                out.append(
                    Disagreement(
                        entry["condition"],
                        metric,
                        ours,
                        paper,
                        _why(spec, entry["condition"], metric),
                    )
                )
    return out


@dataclass(frozen=True)
class ClaimCheck:
    """An ordering of the paper, and whether ours holds it."""

    claim: Claim
    means: tuple[float | None, ...]
    holds: bool

    def sentence(self) -> str:
        shown = ", ".join("—" if m is None else f"{m:.4g}" for m in self.means)
        verdict = "holds" if self.holds else "does NOT hold"
        why = "" if self.holds else f" {self.claim.why_not or 'Not explained yet.'}"
        return f"{self.claim.text} ({self.claim.metric}: {shown}): {verdict}.{why}"


def check_claims(spec: ExperimentSpec, table: Sequence[dict[str, Any]]) -> list[ClaimCheck]:
    """Each claim of ``spec`` checked on the mean over the conditions each of its
    patterns matches; a pattern matching nothing leaves the claim unchecked (holds)."""
    out = []
    for claim in spec.claims:
        means: list[float | None] = []
        for pattern in claim.order:
            vals = [
                e[claim.metric]
                for e in table
                if fnmatch.fnmatchcase(e["condition"], pattern)
                and not math.isnan(e.get(claim.metric, math.nan))
            ]
            means.append(sum(vals) / len(vals) if vals else None)
        known = [m for m in means if m is not None]
        holds = all(a <= b for a, b in itertools.pairwise(known))
        out.append(ClaimCheck(claim, tuple(means), holds))
    return out
