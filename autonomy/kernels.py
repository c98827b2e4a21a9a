"""The optional compiled kernels, and whether they are there.

Some hot paths are far from what the hardware does in numpy, on small boxes by its
per-call overhead and on whole maps by its passes. ``setup.py`` builds them as two
small C extensions on Linux x86-64; elsewhere, or where the build failed, the numpy
code runs.

- ``refresh`` (``autonomy/_refresh.c``): the metric refresh of
  :class:`~autonomy.running_metrics.RunningMetrics` (and, for a recorded run, each cell's
  recorded byte, exactly as numpy's cast writes it). Its logarithms come from glibc's
  vector math library, which rounds the last float32 bit otherwise than numpy:
  entropies move by about 1e-9 relative. No decision reads them.
- ``ig_screen`` (the same module): the IG planner's float32 screen
  (:func:`autonomy.screening.negative_gain`) in one pass, with the same logarithms:
  its gains keep within the screen's bound of the float64 ones, and the decisions
  the screen proves stay the float64 gains' to the bit.
- ``bayes_box``, ``bayes_update_box``, ``reference_sweep``, ``lbp_solve``,
  ``misalignment_pairs``, ``fuse_scalar``, ``fuse_box`` (``autonomy/_exact.c``, the
  LBP kernels in ``autonomy/_exact_lbp.c``, the fusions in ``autonomy/_exact_fuse.c``):
  a team's Bayes fusion of a news box, the Bayes update of a footprint, the reference
  refinement's LBP sweep, the general LBP loop (evidence mode's solves), a team's
  misalignment sums, an averaging rule's whole-map fusion with one news value and
  its exchange (the news box, and 0.5 around it), in IEEE
  arithmetic in numpy's order: the same numbers, and so the same decisions, to the
  bit. ``ring_records`` and ``byte_changes``, in the same module
  (``autonomy/_exact_record.c``), are the recording's: a map's changed boxes from the
  bytes ``refresh`` keeps into the shared ring, with their hand-over heads (the
  numpy path of ``BeliefRing.fill``, box by box, to the byte), and the record of a box that the
  recording process (``missions._belief_sink``, which loads the module's file on its
  own) makes: the same changes, and the same box of changed ones, as numpy's.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

__all__ = [
    "COMPILED_EXACT",
    "COMPILED_METRICS",
    "bayes_box",
    "bayes_update_box",
    "bounds",
    "byte_changes",
    "fuse_box",
    "fuse_scalar",
    "ig_screen",
    "lbp_solve",
    "misalignment_pairs",
    "readable",
    "reference_sweep",
    "refresh",
    "ring_records",
]

refresh: Callable[..., tuple[float, float, float, float]] | None
ig_screen: Callable[..., None] | None
bayes_box: Callable[..., int] | None
bayes_update_box: Callable[..., None] | None
reference_sweep: Callable[..., float] | None
misalignment_pairs: Callable[..., None] | None
lbp_solve: Callable[..., tuple[float, bool, int, int]] | None
fuse_scalar: Callable[..., None] | None
fuse_box: Callable[..., int] | None
byte_changes: Callable[..., tuple[int, int, int, int]] | None
ring_records: Callable[..., tuple[bytes, int, int]] | None

try:
    from autonomy._refresh import ig_screen, refresh
except ImportError:  # pragma: no cover - depends on the platform
    refresh = ig_screen = None
try:
    from autonomy._exact import (
        bayes_box,
        bayes_update_box,
        byte_changes,
        fuse_box,
        fuse_scalar,
        lbp_solve,
        misalignment_pairs,
        reference_sweep,
        ring_records,
    )
except ImportError:  # pragma: no cover - depends on the platform
    bayes_box = bayes_update_box = lbp_solve = misalignment_pairs = reference_sweep = None
    byte_changes = fuse_box = fuse_scalar = ring_records = None

COMPILED_METRICS = refresh is not None
"""Whether :class:`~autonomy.running_metrics.RunningMetrics` refreshes in C by default."""
COMPILED_EXACT = bayes_box is not None
"""Whether the bit-identical kernels (fusion, Bayes update, the LBP sweeps,
misalignment, the recording's bytes) run."""


def readable(a: Any, dtype: Any) -> bool:
    """Whether a kernel can take ``a`` as it is: a C-contiguous array of ``dtype``."""
    return bool(getattr(a, "dtype", None) == dtype and a.flags.c_contiguous)


def bounds(rows: slice, cols: slice, shape: tuple[int, int]) -> tuple[int, int, int, int] | None:
    """A box of a map ``shape`` as the kernels take it, ``(r0, r1, c0, c1)`` with
    ``r0 <= r1`` and ``c0 <= c1``; None for slices with a step (numpy takes those)."""
    r0, r1, r_step = rows.indices(shape[0])
    c0, c1, c_step = cols.indices(shape[1])
    if r_step != 1 or c_step != 1:
        return None
    return r0, max(r0, r1), c0, max(c0, c1)
