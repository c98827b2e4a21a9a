"""The progress bar of a run: steps done, rate and time left, on a terminal only.

A thin wrapper over tqdm (off when stderr is not a terminal, so logs and CI output
stay clean): ``progress(step, steps)`` after every step, :meth:`StepProgress.close`
at the end.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Never

from tqdm import tqdm

__all__ = ["Progress", "StepProgress"]

Progress = Callable[[int, int], None]
"""``progress(step, steps)``: called by a run after every step."""


class StepProgress:
    """``progress(step, steps)``: a bar that shows ``step`` of ``steps`` done.

    Parameters
    ----------
    label : str
        Shown before the bar (the mission's name).
    unit : str
        What is counted ("step"; an experiment counts runs).
    """

    def __init__(self, label: str, unit: str = "step") -> None:
        self._label = label
        self._unit = unit
        self._bar: tqdm[Never] | None = None

    def __call__(self, step: int, steps: int) -> None:
        bar = self._bar
        if bar is None:
            # disable=None: off when stderr is not a terminal.
            bar = self._bar = tqdm(
                total=steps, desc=self._label, unit=self._unit, disable=None, file=sys.stderr
            )
        bar.update(step - bar.n)

    def write(self, line: str) -> None:
        """Print a line to stdout without breaking the bar."""
        tqdm.write(line, file=sys.stdout)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
