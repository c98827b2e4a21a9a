import numpy as np

def refresh(
    belief: np.ndarray,
    cell_h: np.ndarray,
    truth: np.ndarray | None,
    sq: np.ndarray | None,
    quantised: np.ndarray | None,
    cols: int,
    r0: int,
    r1: int,
    c0: int,
    c1: int,
    /,
) -> tuple[float, float, float, float]: ...
def ig_screen(
    belief: np.ndarray,
    out: np.ndarray,
    k: float,
    fp: float,
    fn: float,
    h_fp: float,
    dh: float,
    /,
) -> None: ...
