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
