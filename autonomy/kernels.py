"""The optional compiled kernels, and whether they are there.

Two hot paths are far from what the hardware does in numpy, on small boxes by its
per-call overhead and on whole maps by its passes: the metric refresh of
:class:`~autonomy.belief.RunningMetrics` and a team's Bayes fusion of news boxes.
``setup.py`` builds each as a small C extension on Linux x86-64; elsewhere, or where
the build failed, the numpy code runs.

- ``refresh`` (``autonomy/_refresh.c``): the entropies' logarithms come from glibc's
  vector math library, which rounds the last float32 bit otherwise than numpy:
  entropies move by about 1e-9 relative. No decision reads them.
- ``bayes_box`` (``autonomy/_fusion.c``): IEEE arithmetic in numpy's order, the same
  beliefs to the bit.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

__all__ = ["COMPILED_FUSION", "COMPILED_METRICS", "bayes_box", "refresh"]

refresh: Callable[..., tuple[float, float, float, float]] | None
bayes_box: Callable[..., int] | None

try:
    from autonomy._refresh import refresh
except ImportError:  # pragma: no cover - depends on the platform
    refresh = None
try:
    from autonomy._fusion import bayes_box
except ImportError:  # pragma: no cover - depends on the platform
    bayes_box = None

COMPILED_METRICS = refresh is not None
"""Whether :class:`~autonomy.belief.RunningMetrics` refreshes in C by default."""
COMPILED_FUSION = bayes_box is not None
"""Whether Bayes fusion of news boxes runs in C."""


def readable(a: Any, dtype: Any) -> bool:
    """Whether a kernel can take ``a`` as it is: a C-contiguous array of ``dtype``."""
    return bool(getattr(a, "dtype", None) == dtype and a.flags.c_contiguous)
