"""``.npz`` files compressed for speed: what ``np.savez_compressed`` writes (a zip of
``.npy`` files, deflated), made by ISA-L's deflate where it is installed.

A run's final maps are written once per run, and an experiment makes a thousand
runs. For four 400 × 400 maps of a team fusing whole maps, ``np.savez_compressed``
(zlib level 6) takes 97 ms, zlib level 1 44 ms, ISA-L's level 2 13 ms for a file as
small as zlib level 1's (1.67 MB against 1.66). Deflate is deflate: ``np.load`` (and
any unzip) reads them all. Where ISA-L is not installed (it is a dependency on the
platforms it has wheels for), zlib level 1 writes the file.
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from types import ModuleType
from typing import IO

import numpy as np

_isal: ModuleType | None
try:
    from isal import isal_zlib as _isal
except ImportError:  # pragma: no cover - a platform without ISA-L's wheels
    _isal = None

__all__ = ["save_npz"]

_ZLIB_LEVEL = 1
_ISAL_LEVEL = 2  # of 0-3: level 1's files are 5 % larger, for 0.5 ms less


def save_npz(path: Path, **arrays: np.ndarray) -> None:
    """Write ``arrays`` to ``path`` as ``np.savez_compressed`` would, faster.

    Parameters
    ----------
    path : Path
        The file (its name as given: no ``.npz`` is added).
    **arrays : ndarray
        By the name ``np.load`` gives them back under; no object arrays.
    """
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED, compresslevel=_ZLIB_LEVEL) as zf:
        for name, value in arrays.items():
            with zf.open(f"{name}.npy", "w", force_zip64=True) as f:
                _deflate_with(_isal, f)
                np.lib.format.write_array(f, np.asanyarray(value), allow_pickle=False)


def _deflate_with(library: ModuleType | None, entry: IO[bytes]) -> None:
    """Have a zip entry opened for writing, nothing written yet, deflated by
    ``library`` (a module with zlib's ``compressobj``; None: zipfile's zlib).

    zipfile takes no compressor of ours: this replaces the one it made for the entry
    (its ``_compressor``, which it feeds the data and flushes at close; CRC and sizes
    stay zipfile's). An entry without one is left to zlib."""
    if library is not None and hasattr(entry, "_compressor"):
        # Raw deflate (no zlib header), as zipfile's own: wbits -15.
        entry._compressor = library.compressobj(_ISAL_LEVEL, library.DEFLATED, -15)
