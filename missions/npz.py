"""``.npz`` files compressed for speed: what ``np.savez_compressed`` writes, at zlib
level 1 instead of its default 6.

A run's final maps are written once per run, and an experiment makes a thousand
runs: for four 400 × 400 maps, level 1 takes 44 ms where the default takes 97 ms,
for a file 10 % larger (1.4 MB against 1.3 MB). ``np.load`` reads it as any other.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

__all__ = ["save_npz"]

_LEVEL = 1


def save_npz(path: Path, **arrays: np.ndarray) -> None:
    """Write ``arrays`` to ``path`` as ``np.savez_compressed`` would, faster.

    Parameters
    ----------
    path : Path
        The file (its name as given: no ``.npz`` is added).
    **arrays : ndarray
        By the name ``np.load`` gives them back under; no object arrays.
    """
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED, compresslevel=_LEVEL) as zf:
        for name, value in arrays.items():
            with zf.open(f"{name}.npy", "w", force_zip64=True) as f:
                np.lib.format.write_array(f, np.asanyarray(value), allow_pickle=False)
