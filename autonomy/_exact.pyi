from collections.abc import Sequence

import numpy as np

def bayes_box(
    belief: np.ndarray,
    observed: np.ndarray,
    news: np.ndarray,
    carried: np.ndarray,
    cols: int,
    r0: int,
    r1: int,
    c0: int,
    c1: int,
    lo: float,
    hi: float,
    map_lo: float,
    map_hi: float,
    /,
) -> int: ...
def bayes_update_box(
    belief: np.ndarray,
    z: np.ndarray,
    cols: int,
    r0: int,
    r1: int,
    c0: int,
    c1: int,
    ratio0: float,
    ratio1: float,
    lo: float,
    hi: float,
    /,
) -> None: ...
def reference_sweep(
    u: np.ndarray, out: np.ndarray, t: float, odds_lo: float, odds_hi: float, /
) -> float: ...
def misalignment_pairs(
    maps: Sequence[np.ndarray],
    pairs: np.ndarray,
    out: np.ndarray,
    rows: int,
    cols: int,
    r0: int,
    r1: int,
    c0: int,
    c1: int,
    tile: int,
    out_cols: int,
    /,
) -> None: ...
def lbp_solve(
    odds: np.ndarray,
    messages: np.ndarray,
    p: np.ndarray,
    inactive: np.ndarray | None,
    t: float,
    tol: float,
    max_iterations: int,
    margin: int,
    /,
) -> tuple[float, bool, int, int]: ...
def byte_changes(
    box: np.ndarray,
    held: np.ndarray,
    cols: int,
    r0: int,
    r1: int,
    c0: int,
    c1: int,
    /,
) -> tuple[int, int, int, int]: ...
def ring_records(
    ring: np.ndarray,
    next: int,
    free_until: int,
    quantised: np.ndarray,
    rows: int,
    cols: int,
    boxes: Sequence[tuple[slice, slice]],
    step: int,
    uav: int,
    f0: int,
    f1: int,
    f2: int,
    f3: int,
    /,
) -> tuple[bytes, int, int]: ...
def fuse_scalar(
    b: np.ndarray, rule: int, x: float, y: float, z: float, lo: float, hi: float, /
) -> None: ...
def fuse_box(
    belief: np.ndarray,
    observed: np.ndarray,
    news: np.ndarray,
    carried: np.ndarray,
    cols: int,
    r0: int,
    r1: int,
    c0: int,
    c1: int,
    rule: int,
    x: float,
    y: float,
    z: float,
    xn: float,
    kn: float,
    zn: float,
    lo: float,
    hi: float,
    /,
) -> int: ...
