"""The compiled kernels (autonomy.kernels) against the numpy paths."""

import numpy as np
import pytest

from autonomy.belief import BELIEF_EPS
from autonomy.kernels import COMPILED_EXACT, COMPILED_METRICS
from autonomy.running_metrics import RunningMetrics
from tests.conftest import KERNELS_BUILT_HERE as BUILT_HERE
from tests.conftest import needs_kernel


def test_the_kernels_are_built_exactly_where_setup_builds_them():
    # An install on Linux x86-64 that lost a kernel (a compiler missing, a build
    # error setup.py let pass) runs several times slower: that must not go unnoticed.
    missing = (
        "the compiled kernels are missing: on Linux x86-64, pip install builds them with a "
        "C compiler and the Python headers (Debian: apt install gcc python3-dev), then "
        "reinstall; without them numpy runs the same code, slower"
    )
    assert COMPILED_METRICS == BUILT_HERE, missing
    assert COMPILED_EXACT == BUILT_HERE, missing


def _twins(rng, n=96, truth=True):
    belief = rng.uniform(0.02, 0.98, (n, n))
    belief[rng.random(belief.shape) < 0.2] = 0.5
    t = (rng.random(belief.shape) < 0.5).astype(np.float64) if truth else None
    observed = np.ones(belief.shape, dtype=bool)
    return belief, (
        RunningMetrics(belief, observed, t, compiled=False),
        RunningMetrics(belief, observed, t, compiled=BUILT_HERE),
    )


def _boxes(rng, n, count):
    """Whole maps, full rows, single cells and boxes of every width at odd offsets."""
    boxes = [(slice(0, n), slice(0, n)), (slice(7, 40), slice(0, n)), (slice(n - 1, n),) * 2]
    for k in range(count):
        r0, c0 = rng.integers(0, n - 1, 2)
        boxes.append((slice(r0, int(rng.integers(r0 + 1, n + 1))), slice(c0, c0 + 1 + k % 40)))
    return boxes


@pytest.mark.parametrize("with_truth", [True, False])
def test_compiled_refresh_follows_the_numpy_path(with_truth):
    rng = np.random.default_rng(5)
    belief, (numpy_rm, compiled_rm) = _twins(rng, truth=with_truth)
    n = belief.shape[0]
    for rows, cols in _boxes(rng, n, 120):
        belief[rows, cols] = np.clip(
            belief[rows, cols] * rng.uniform(0.3, 1.7, belief[rows, cols].shape), 1e-9, 1 - 1e-9
        )
        for rm in (numpy_rm, compiled_rm):
            rm.refresh(rows, cols, newly_observed=0)
        # The logarithms' last float32 bit and the order of the sums differ, no more.
        assert compiled_rm.entropy == pytest.approx(numpy_rm.entropy, rel=1e-8)
        if with_truth:
            assert compiled_rm.mse == pytest.approx(numpy_rm.mse, rel=1e-12)
        else:
            assert np.isnan(compiled_rm.mse) and np.isnan(numpy_rm.mse)
    cells = compiled_rm._cell_h.astype(np.float64)
    reference = numpy_rm._cell_h.astype(np.float64)
    assert np.max(np.abs(cells - reference) / np.abs(reference)) < 3e-7
    h, m, _ = compiled_rm.exact()
    assert compiled_rm.entropy == pytest.approx(h, rel=1e-6)
    if with_truth:
        assert compiled_rm.mse == pytest.approx(m, rel=1e-12)


@needs_kernel
def test_a_compiled_cell_depends_on_its_belief_alone():
    # Vectorised loops end in a scalar remainder whose logarithms round otherwise: a
    # cell's stored entropy must not depend on where its box starts or ends.
    rng = np.random.default_rng(6)
    belief, (_, whole) = _twins(rng, n=101)
    n = belief.shape[0]
    whole.refresh(slice(0, n), slice(0, n), newly_observed=0)
    _ = whole.entropy
    expected = whole._cell_h.copy()
    _, (_, pieces) = _twins(np.random.default_rng(7), n=101)
    pieces._belief[...] = belief  # the same map, refreshed in pieces
    for rows, cols in _boxes(rng, n, 400)[2:]:
        pieces.refresh(rows, cols, newly_observed=0)
        _ = pieces.entropy
    pieces.refresh(slice(0, n), slice(0, n), newly_observed=0)
    for width in range(1, 40):  # every remainder of every vector width
        for c0 in range(0, n - width, 13):
            pieces.refresh(slice(3, 4), slice(c0, c0 + width), newly_observed=0)
            _ = pieces.entropy
            assert np.array_equal(pieces._cell_h, expected), (width, c0)
    assert pieces.entropy == pytest.approx(whole.entropy, rel=1e-12)


@needs_kernel
def test_compiled_refresh_takes_certain_cells_and_the_clip_limits():
    belief = np.full((3, 17), 0.5)
    rm = RunningMetrics(belief, np.ones(belief.shape, dtype=bool), compiled=True)
    belief[0] = 0.0
    belief[1] = 1.0
    belief[2, :8] = BELIEF_EPS
    belief[2, 8:] = 1.0 - BELIEF_EPS
    rm.refresh(slice(0, 3), slice(0, 17), newly_observed=0)
    h, _, _ = rm.exact()
    entropy = rm.entropy  # the refresh is done at a read
    assert np.all(np.isfinite(rm._cell_h)) and np.all(rm._cell_h[:2] == 0.0)
    assert entropy == pytest.approx(h, rel=1e-6)
    assert 0.0 < entropy < 17 * 3e-11


def test_compiled_true_says_what_it_cannot_do():
    strided = np.full((8, 16), 0.5)[:, ::2]
    observed = np.zeros((8, 8), dtype=bool)
    with pytest.raises(ValueError, match="compiled=True"):
        RunningMetrics(strided, observed, compiled=True)
    # The default takes the numpy path for a map the kernel cannot read.
    rm = RunningMetrics(strided, observed)
    strided[2:5, 1:3] = 0.9
    rm.refresh(slice(2, 5), slice(1, 3), newly_observed=0)
    assert rm.entropy == pytest.approx(rm.exact()[0], rel=1e-6)


def test_loading_the_kernel_keeps_denormals():
    # A library linked with -ffast-math can switch the whole process to flush-to-zero
    # (GCC's crtfastmath), which would move numbers far from the metrics.
    import autonomy.running_metrics  # noqa: F401 - the kernel is loaded with it

    assert np.array([5e-324])[0] * 1.0 > 0.0
    assert np.nextafter(0.0, 1.0) > 0.0


def _random_news(rng, shape):
    from autonomy.news import NewsBelief

    rows, cols = shape
    r0, c0 = int(rng.integers(0, rows - 1)), int(rng.integers(0, cols - 1))
    r1, c1 = int(rng.integers(r0 + 1, rows + 1)), int(rng.integers(c0 + 1, cols + 1))
    box_shape = (r1 - r0, c1 - c0)
    carried = rng.random(box_shape) < 0.7
    belief = np.where(carried, rng.uniform(-0.1, 1.1, box_shape), 0.5)
    belief[rng.random(box_shape) < 0.05] = rng.choice([0.0, 1.0, 1e-15, 1 - 1e-15])
    return NewsBelief(slice(r0, r1), slice(c0, c1), belief, carried, 1, 12.0)


def _twin_mappers(rng):
    """Two Bayes mappers holding the same map, with values beyond every clip, certain
    cells and a NaN, as a map may hold them: one to fuse compiled, one by numpy."""
    from autonomy.mapping import MappingConfig
    from autonomy.reference import BayesMapper
    from autonomy.sensor import SensorModel

    compiled = BayesMapper((37, 53), SensorModel(), MappingConfig(lbp="none"))
    plain = BayesMapper((37, 53), SensorModel(), MappingConfig(lbp="none"))
    start = rng.uniform(-0.05, 1.05, compiled.shape)
    start[0, :4] = [0.0, 1.0, 1e-14, np.nan]
    compiled.belief[...] = plain.belief[...] = start
    return compiled, plain


def _spied(name):
    """The boxes a compiled fusion kernel is called on (a list that fills as it is),
    and the kernel that records them (one that fails where it is not built)."""
    from autonomy import kernels

    calls = []
    kernel = getattr(kernels, name) or (lambda *args: pytest.fail(f"no compiled {name}"))

    def spy(*args):
        calls.append(args[5:9])
        return kernel(*args)

    return calls, spy


@pytest.mark.parametrize("eps", [1e-6, 1e-13, 0.2])
def test_compiled_bayes_fusion_is_the_numpy_path_to_the_bit(eps, monkeypatch):
    from autonomy import kernels
    from autonomy.fusion import FusionParams

    rng = np.random.default_rng(8)
    compiled, plain = _twin_mappers(rng)
    params = FusionParams(eps=eps)
    calls, bayes_box = _spied("bayes_box")
    for _ in range(60):
        news = _random_news(rng, compiled.shape)
        monkeypatch.setattr(kernels, "bayes_box", bayes_box if COMPILED_EXACT else None)
        got = compiled.fuse(news, "bayes", params=params)
        monkeypatch.setattr(kernels, "bayes_box", None)
        with np.errstate(invalid="ignore"):  # the NaN
            expected = plain.fuse(news, "bayes", params=params)
        assert got == expected
        np.testing.assert_array_equal(compiled.belief, plain.belief)  # NaN == NaN here
        np.testing.assert_array_equal(compiled.observed, plain.observed)
        assert compiled._unclipped == plain._unclipped
    assert len(calls) == (60 if COMPILED_EXACT else 0)


@pytest.mark.parametrize("rule", ["weighted", "consensus", "confidence_weighted"])
@pytest.mark.parametrize("eps", [1e-6, 1e-3, 1e-13])
def test_compiled_exchange_of_an_averaging_rule_is_the_numpy_path_to_the_bit(
    rule, eps, monkeypatch
):
    # A map beyond every clip at first (fusion clips it), news boxes of every shape
    # with values beyond the clip, certain ones and a NaN in the map; a clip below
    # BELIEF_EPS, where numpy fuses (its map clip is needed then).
    from autonomy import kernels
    from autonomy.fusion import FusionParams

    rng = np.random.default_rng(9)
    compiled, plain = _twin_mappers(rng)
    params = FusionParams(eps=eps, alpha=float(rng.uniform()), consensus_rate=0.3)
    calls, fuse_box = _spied("fuse_box")
    for k in range(40):
        news = _random_news(rng, compiled.shape)
        altitude = float(rng.uniform(5, 30))
        if k % 9 == 0:  # a box the map changed since the last exchange (not clipped)
            compiled.belief[3:9, 4:20] = plain.belief[3:9, 4:20] = rng.uniform(-0.1, 1.1, (6, 16))
            compiled._left_clip(np.s_[3:9, 4:20])
            plain._left_clip(np.s_[3:9, 4:20])
        monkeypatch.setattr(kernels, "fuse_box", fuse_box if COMPILED_EXACT else None)
        got = compiled.fuse(news, rule, params=params, local_altitude_m=altitude)
        monkeypatch.setattr(kernels, "fuse_box", None)
        expected = plain.fuse(news, rule, params=params, local_altitude_m=altitude)
        assert got == expected
        np.testing.assert_array_equal(compiled.belief, plain.belief)  # NaN == NaN here
        np.testing.assert_array_equal(compiled.observed, plain.observed)
        assert (compiled._clip_eps, compiled._unclipped) == (plain._clip_eps, plain._unclipped)
    assert np.isnan(compiled.belief[0, 3])  # the NaN went through
    assert len(calls) == (40 if COMPILED_EXACT and eps >= BELIEF_EPS else 0)


@needs_kernel
def test_compiled_bayes_fusion_runs_where_it_can():
    from autonomy import kernels
    from autonomy.news import NewsBelief
    from autonomy.reference import _compiled_box

    carried = np.ones((4, 6), dtype=bool)
    news = NewsBelief(slice(1, 5), slice(2, 8), np.full((4, 6), 0.7), carried, 0, 10.0)
    assert kernels.bayes_box is not None and _compiled_box(news, (6, 9)) == (1, 5, 2, 8)
    strided = NewsBelief(slice(1, 5), slice(2, 8), np.full((4, 12), 0.7)[:, ::2], carried, 0, 10.0)
    assert _compiled_box(strided, (6, 9)) is None  # numpy fuses it


@needs_kernel
def test_a_bad_call_of_a_kernel_names_it_and_reads_nothing_beyond_a_buffer():
    from autonomy import kernels

    m, seen, cells = np.zeros((4, 4)), np.zeros((4, 4), bool), np.zeros((4, 4), np.float32)
    pair = np.array([[0, 1, 0]], np.int64)

    def changes(n_box, n_held, *box):
        """byte_changes of a map 4 cells wide, with buffers of these sizes."""
        bufs = tuple(np.zeros(n, np.uint8) for n in (n_box, n_held))
        return lambda: kernels.byte_changes(*bufs, 4, *box)

    def records(quantised, boxes, footprint=(0, 0, 0, 0)):
        """ring_records of a 4 x 4 map into a ring of 64 bytes."""
        ring = np.zeros(64, np.uint8)
        return lambda: kernels.ring_records(ring, 0, 64, quantised, 4, 4, boxes, 1, 0, *footprint)

    q, box = np.zeros(16, np.uint8), (slice(0, 2), slice(0, 2))
    bad = {
        "ring_records: the map's bytes holds 15 bytes, 16 are needed": records(q[1:], [box]),
        "ring_records: the footprint's 65536 is not a u16": records(q, [box], (0, 65536, 0, 1)),
        "bayes_box: the box is outside the map": lambda: kernels.bayes_box(
            m, seen, np.zeros(8), np.zeros(8, bool), 4, 0, 2, 3, 7, 0.1, 0.9, 0.1, 0.9
        ),
        "bayes_box: the news belief holds 32 bytes, 64 are needed": lambda: kernels.bayes_box(
            m, seen, np.zeros(4), np.zeros(8, bool), 4, 0, 2, 0, 4, 0.1, 0.9, 0.1, 0.9
        ),
        "bayes_update_box: the belief holds 128 bytes, 160 are needed": (
            lambda: kernels.bayes_update_box(m, np.zeros(4, np.uint8), 4, 4, 5, 0, 4, 1, 1, 0, 1)
        ),
        "refresh: the box is outside the map": lambda: kernels.refresh(
            m, cells, None, None, None, 4, 0, 1, 2, 1
        ),
        "refresh: the bytes holds 15 bytes, 16 are needed": lambda: kernels.refresh(
            m, cells, None, None, np.zeros(15, np.uint8), 4, 0, 4, 0, 4
        ),
        "misalignment_pairs: the box is not tile-aligned": lambda: kernels.misalignment_pairs(
            [m, m], pair, np.zeros(4), 4, 4, 1, 4, 0, 4, 2, 2
        ),
        "misalignment_pairs: pair 1 names map or slot \\(0, 2, 0\\) outside 2 maps and 1 slots": (
            lambda: kernels.misalignment_pairs(
                [m, m], np.array([[0, 1, 0], [0, 2, 0]], np.int64), np.zeros(4), 4, 4, 0, 4, 0, 4,
                2, 2,
            )
        ),
        "misalignment_pairs: pair 0 names map or slot \\(1, 0, 1\\) outside 2 maps and 1 slots": (
            lambda: kernels.misalignment_pairs(
                [m, m], np.array([[1, 0, 1]], np.int64), np.zeros(4), 4, 4, 0, 4, 0, 4, 2, 2
            )
        ),
        "misalignment_pairs: a map holds 120 bytes, 128 are needed": (
            lambda: kernels.misalignment_pairs(
                [m, np.zeros(15)], pair, np.zeros(4), 4, 4, 0, 4, 0, 4, 2, 2
            )
        ),
        "misalignment_pairs: the pairs must be int64": lambda: kernels.misalignment_pairs(
            [m, m], np.zeros(4, np.int64), np.zeros(4), 4, 4, 0, 4, 0, 4, 2, 2
        ),
        "lbp_solve: the messages must be": lambda: kernels.lbp_solve(
            m, np.ones((4, 4, 8))[:, :, ::2], m.copy(), None, 0.5, 0.0, 10, 2
        ),
        "lbp_solve: the marginals holds 8 bytes, 128 are needed": lambda: kernels.lbp_solve(
            m, np.ones((4, 4, 4)), np.zeros(1), None, 0.5, 0.0, 10, 2
        ),
        "reference_sweep: u must be a 2-D float64 array": lambda: kernels.reference_sweep(
            np.zeros((3, 3), np.float32), np.zeros((3, 3)), 0.5, 1e-30, 1e30
        ),
        "byte_changes: the box holds 12 bytes, 16 are needed": changes(12, 16, 0, 4, 0, 4),
        "byte_changes: the held bytes holds 15 bytes, 16 are needed": changes(16, 15, 0, 4, 0, 4),
        "byte_changes: the box holds 5 bytes, 6 are needed": changes(5, 16, 1, 3, 1, 4),
        "byte_changes: the box is outside the map": changes(16, 16, 0, 2, 3, 5),
        "fuse_box: the box is outside the map": lambda: kernels.fuse_box(
            m, seen, np.zeros(8), np.zeros(8, bool), 4, 0, 2, 3, 7, 0, *[0.5] * 6, 0.1, 0.9
        ),
        "fuse_box: the news's carried mask holds 4 bytes, 6 are needed": lambda: kernels.fuse_box(
            m, seen, np.zeros(6), np.zeros(4, bool), 4, 1, 3, 1, 4, 0, *[0.5] * 6, 0.1, 0.9
        ),
        "fuse_box: the map holds 96 bytes, not rows of 5 doubles": lambda: kernels.fuse_box(
            np.zeros(12), seen, np.zeros(1), np.zeros(1, bool), 5, 0, 1, 0, 1, 0, *[0.5] * 6, 0, 1
        ),
        "fuse_box: no rule 3": lambda: kernels.fuse_box(
            m, seen, np.zeros(1), np.zeros(1, bool), 4, 0, 1, 0, 1, 3, *[0.5] * 6, 0.1, 0.9
        ),
    }  # fmt: skip
    for message, call in bad.items():
        with pytest.raises(ValueError, match=message):
            call()
    wrong_types = {
        "ring_records: a box is a tuple of two slices": records(q, [box, (0, 2, 0, 2)]),
        "ring_records: the boxes must be a sequence": records(q, 3),
    }
    for message, call in wrong_types.items():
        with pytest.raises(TypeError, match=message):
            call()


def _with_and_without(monkeypatch, name):
    """``run(use, f, *args, **kwargs)``: ``f(*args, **kwargs)`` with the compiled
    kernel ``name`` (use=True; it must be built where setup.py builds it) or with
    numpy (use=False)."""
    from autonomy import kernels

    compiled = getattr(kernels, name)
    assert (compiled is not None) == BUILT_HERE

    def run(use, f, *args, **kwargs):
        monkeypatch.setattr(kernels, name, compiled if use else None)
        return f(*args, **kwargs)

    return run


def test_compiled_ig_screen_is_numpys_float32_screen_but_for_last_bits(monkeypatch):
    # Decisions rest on the screen's bound (test_screening checks both paths keep
    # within a quarter of it); this checks the kernel's cells in every box geometry.
    from autonomy.planners import information_gain
    from autonomy.scratch import Scratch
    from autonomy.screening import CELL_ERROR_NATS, negative_gain

    run = _with_and_without(monkeypatch, "ig_screen")
    rng = np.random.default_rng(21)
    belief = rng.uniform(0.0, 1.0, (96, 96))
    belief[rng.random(belief.shape) < 0.2] = 0.5
    belief[rng.random(belief.shape) < 0.1] = 1e-6
    for box in _boxes(rng, 96, 60):
        fp = float(rng.choice([1e-6, 0.05, 0.3, 0.4999]))
        fn = float(rng.choice([fp, 0.02, 0.45]))
        got = run(True, negative_gain, belief[box], fp, fn, Scratch()).copy()
        want = run(False, negative_gain, belief[box], fp, fn, Scratch())
        assert got.dtype == np.float32 and got.shape == want.shape
        assert np.all(got <= 0.0)
        exact = information_gain(belief[box], false_positive=fp, false_negative=fn)
        assert np.max(np.abs(exact + got), initial=0.0) < CELL_ERROR_NATS / 4
        # Each float32 screen is within 1.8e-7 nats of the float64 gain (test_screening).
        np.testing.assert_allclose(got, want, rtol=0.0, atol=4e-7)


@pytest.mark.parametrize("w_same", [0.7, 0.5, 0.95, 0.0, 1.0])
def test_compiled_reference_sweep_is_the_numpy_path_to_the_bit(w_same, monkeypatch):
    from autonomy import crf

    run = _with_and_without(monkeypatch, "reference_sweep")
    rng = np.random.default_rng(9)
    belief = rng.uniform(1e-12, 1 - 1e-12, (120, 90))
    belief[rng.random(belief.shape) < 0.1] = rng.choice([0.0, 1.0, 0.5, 1e-300, 1 - 1e-16])
    regions = [
        (slice(0, 0), slice(0, 5)),
        (slice(3, 4), slice(0, 1)),
        (slice(0, 120), slice(0, 90)),
    ]
    for _ in range(80):
        r0, c0 = rng.integers(0, 119), rng.integers(0, 89)
        regions.append((slice(r0, r0 + rng.integers(1, 60)), slice(c0, c0 + rng.integers(1, 60))))
    regions.append((slice(100, 20, -3), slice(80, 3, -2)))  # any strides
    for box in regions:
        u = belief[box]
        for tol in (0.0, 0.05):
            with np.errstate(divide="ignore", invalid="ignore"):
                want = run(False, crf.loopy_bp, u, w_same, max_iterations=1, tol=tol)
            got = run(True, crf.loopy_bp, u, w_same, max_iterations=1, tol=tol)
            np.testing.assert_array_equal(got.marginals, want.marginals)
            assert (got.residual, got.converged, got.iterations) == (
                want.residual, want.converged, want.iterations,
            )  # fmt: skip


@pytest.mark.parametrize("z_dtype", [np.uint8, np.bool_, np.int64])
def test_compiled_bayes_update_is_the_numpy_path_to_the_bit(z_dtype, monkeypatch):
    from autonomy.mapping import MappingConfig
    from autonomy.reference import ReferenceMapper
    from autonomy.sensor import Observation, SensorModel

    run = _with_and_without(monkeypatch, "bayes_update_box")
    # Asymmetric rates per level, and the reference refinement (its sweep compiled).
    levels = (5.0, 10.0, 15.0)
    sensor = SensorModel(
        level_altitudes_m=levels,
        false_positive_rates=(0.05, 0.1, 0.2),
        false_negative_rates=(0.3, 0.2, 0.1),
    )
    config = MappingConfig(lbp="reference", weights="biased", biased_w=0.7)
    maps = [ReferenceMapper((60, 70), sensor, config) for _ in range(2)]
    rng = np.random.default_rng(10)
    start = rng.uniform(0.0, 1.0, (60, 70))
    start[rng.random(start.shape) < 0.05] = rng.choice([0.0, 1.0, 1e-13])
    for m in maps:
        m.belief[...] = start
    for _ in range(120):
        r0, c0 = int(rng.integers(0, 59)), int(rng.integers(0, 69))
        rows, cols = (
            slice(r0, r0 + int(rng.integers(1, 25))),
            slice(c0, c0 + int(rng.integers(1, 25))),
        )
        shape = (min(rows.stop, 60) - r0, min(cols.stop, 70) - c0)
        z = rng.choice([0, 1, 2, 255], shape).astype(z_dtype)
        obs = Observation(slice(r0, r0 + shape[0]), slice(c0, c0 + shape[1]), z, 0.0, 0.0,
                          float(rng.choice(levels)))  # fmt: skip
        regions = []
        for use, m in zip((True, False), maps, strict=True):
            with np.errstate(divide="ignore", invalid="ignore"):
                regions.append(run(use, m.integrate, obs))
        np.testing.assert_array_equal(maps[0].belief, maps[1].belief)
        np.testing.assert_array_equal(maps[0].observed, maps[1].observed)
        assert regions[0] == regions[1]


@pytest.mark.parametrize("shape", [(103, 77), (400, 400), (25, 24)])
def test_compiled_misalignment_sums_are_the_numpy_path_to_the_bit(shape, monkeypatch):
    from autonomy.alignment import Misalignment

    # The kernel adds a tile's columns as numpy's pairwise sum does (eight partial
    # sums): a numpy that summed otherwise would fail this, by about 1e-16. Between
    # reads, one map changes, or several (pairs with the same boxes are summed in one
    # call, band by band), or any map (every pair at once).
    run = _with_and_without(monkeypatch, "misalignment_pairs")
    rng = np.random.default_rng(11)
    maps = [rng.uniform(0.0, 1.0, shape) for _ in range(4)]
    compiled, plain = Misalignment(maps), Misalignment(maps)
    for _ in range(40):
        for _ in range(int(rng.integers(1, 4))):
            k = int(rng.integers(0, 5))  # 4: any map
            r0, c0 = int(rng.integers(0, shape[0])), int(rng.integers(0, shape[1]))
            rows = slice(r0, min(r0 + int(rng.integers(1, shape[0] + 1)), shape[0]))
            cols = slice(c0, min(c0 + int(rng.integers(1, shape[1] + 1)), shape[1]))
            for changed in range(4) if k == 4 else [k]:
                maps[changed][rows, cols] = rng.uniform(0.0, 1.0, maps[changed][rows, cols].shape)
            for m in (compiled, plain):
                m.changed(rows, cols, of=None if k == 4 else k)
        assert run(True, lambda: compiled.value) == run(False, lambda: plain.value)
        np.testing.assert_array_equal(compiled._sums, plain._sums)


@needs_kernel
def test_compiled_misalignment_of_every_pair_at_once_is_each_pair_alone():
    from autonomy import kernels
    from autonomy.alignment import TILE_CELLS

    rng = np.random.default_rng(12)
    rows, cols = 110, 83  # short last tiles both ways
    maps = [rng.uniform(0.0, 1.0, (rows, cols)) for _ in range(5)]
    pairs = np.array([(i, j) for i in range(5) for j in range(i + 1, 5)], np.int64)
    grid = (-(-rows // TILE_CELLS), -(-cols // TILE_CELLS))
    together, alone = np.full((len(pairs), *grid), np.nan), np.full((len(pairs), *grid), np.nan)
    triples = np.column_stack([pairs, np.arange(len(pairs))])
    box = (25, rows, 0, 75)
    kernels.misalignment_pairs(maps, triples, together, rows, cols, *box, TILE_CELLS, grid[1])
    for t in triples:
        kernels.misalignment_pairs(maps, t[None], alone, rows, cols, *box, TILE_CELLS, grid[1])
    np.testing.assert_array_equal(together, alone)
    # Only the box's tiles are written: the first band and the last column stay.
    assert np.isnan(together[:, 0]).all() and np.isnan(together[:, :, -1]).all()
    a, b = maps[int(pairs[3, 0])], maps[int(pairs[3, 1])]
    np.testing.assert_allclose(together[3, 1, 0], np.abs(a[25:50, :25] - b[25:50, :25]).sum())


def _active_cells(kind: str, shape: tuple[int, int], rng: np.random.Generator):
    """None (all active), inactive cells scattered over every row, or inactive bands of
    rows and columns with whole rows active between them (the kernel silences only the
    rows that hold an inactive cell)."""
    if kind == "none":
        return None
    if kind == "scattered":
        return rng.random(shape) < 0.8
    active = np.ones(shape, bool)
    active[rng.random(shape[0]) < 0.3] = False
    active[:, rng.random(shape[1]) < 0.1] = False
    return active


@pytest.mark.parametrize("with_active", ["none", "scattered", "bands"])
def test_compiled_lbp_iterations_are_the_numpy_path_to_the_bit(with_active, monkeypatch):
    from autonomy import crf

    run = _with_and_without(monkeypatch, "lbp_solve")
    rng = np.random.default_rng(12)
    for case in range(40):
        shape = (int(rng.integers(1, 40)), int(rng.integers(1, 40)))
        odds = np.exp(rng.uniform(-12, 12, shape))
        odds[rng.random(shape) < 0.05] = rng.choice([1e-30, 1e30, 1.0])
        # Warm-started messages in a window of a larger array, as a mapper's.
        big = 1.0 + rng.uniform(-0.5, 2.0, (4, shape[0] + 6, shape[1] + 4))
        window = (slice(3, 3 + shape[0]), slice(1, 1 + shape[1]))
        active = _active_cells(with_active, shape, rng)
        w_same = float(rng.uniform(0.55, 0.95))
        iterations = int(rng.integers(2, 60))
        tol = float(rng.choice([0.0, 1e-9, 1e-4]))
        results = []
        for use in (True, False):
            msgs = crf.Messages(big.copy()).window(*window)
            res = run(use, crf.loopy_bp, odds, w_same, messages=msgs, active=active,
                      max_iterations=iterations, tol=tol, unary_is_odds=True)  # fmt: skip
            results.append((res, msgs.data.copy()))
        (got, got_msgs), (want, want_msgs) = results
        np.testing.assert_array_equal(got.marginals, want.marginals)
        np.testing.assert_array_equal(got_msgs, want_msgs)
        assert (got.residual, got.converged, got.iterations) == (
            want.residual, want.converged, want.iterations,
        ), case  # fmt: skip


def test_compiled_evidence_mode_is_the_numpy_path_to_the_bit(monkeypatch):
    from autonomy.mapping import MappingConfig, make_mapper
    from autonomy.sensor import Observation, SensorModel

    run = _with_and_without(monkeypatch, "lbp_solve")
    config = MappingConfig(lbp="evidence", weights="biased", region="margin")
    maps = [make_mapper(60, SensorModel(), config) for _ in range(2)]
    rng = np.random.default_rng(13)
    for _ in range(25):
        r0, c0 = (int(v) for v in rng.integers(0, 45, 2))
        size = int(rng.integers(3, 15))
        z = (rng.random((size, size)) < 0.5).astype(np.uint8)
        obs = Observation(slice(r0, r0 + size), slice(c0, c0 + size), z, 0.0, 0.0, 10.0)
        for use, m in zip((True, False), maps, strict=True):
            run(use, m.integrate, obs)
        np.testing.assert_array_equal(maps[0].belief, maps[1].belief)
        np.testing.assert_array_equal(maps[0].messages.data, maps[1].messages.data)


def test_bounds_are_a_box_as_the_kernels_take_it():
    from autonomy.kernels import bounds

    assert bounds(slice(2, 5), slice(None, 4), (10, 8)) == (2, 5, 0, 4)
    assert bounds(slice(3, 20), slice(6, 2), (10, 8)) == (3, 10, 6, 6)  # clipped, empty
    assert bounds(slice(0, 6, 2), slice(0, 4), (10, 8)) is None  # a step: numpy's


def _byte_edges(rng):
    """A belief of 70 x 90 cells holding every byte's edges, one ulp either side, and
    the ends a belief can take."""
    belief = rng.uniform(0.0, 1.0, (70, 90))
    edges = np.arange(256) / 256.0
    special = np.concatenate(
        [edges, np.nextafter(edges, 0.0), np.nextafter(edges, 1.0)[:-1], [0.0, BELIEF_EPS]]
    )
    special = np.concatenate([special, [1.0 - BELIEF_EPS, np.nextafter(1.0, 0.0)]])
    belief.flat[rng.choice(belief.size, special.size, replace=False)] = special
    return belief


def test_recorded_bytes_follow_every_refresh_on_both_paths():
    # Asked for after some changes (pending, not yet refreshed) and then after each
    # of many boxes, a strided one among them (numpy's, on the compiled path too):
    # always the bytes of the map as it is, the same on both paths.
    from autonomy.running_metrics import quantise_below_1

    rng = np.random.default_rng(8)
    belief, twins = _twins(rng)
    n = belief.shape[0]
    boxes = _boxes(rng, n, 60)
    boxes.insert(5, (slice(3, 60, 3), slice(1, 90, 2)))
    for rm in twins:
        rm.refresh(slice(0, 10), slice(0, n))
    belief[:10] = rng.uniform(0.01, 0.99, (10, n))
    for i, (rows, cols) in enumerate(boxes):
        for rm in twins:
            np.testing.assert_array_equal(rm.recorded_bytes(), quantise_below_1(belief), f"box {i}")
        belief[rows, cols] = rng.uniform(1e-6, 1 - 1e-6, belief[rows, cols].shape)
        for rm in twins:
            rm.refresh(rows, cols)
    for rm in twins:
        np.testing.assert_array_equal(rm.recorded_bytes(), quantise_below_1(belief))


@needs_kernel
def test_compiled_refresh_writes_the_recorded_bytes_as_numpy_does():
    from autonomy import kernels
    from autonomy.running_metrics import quantise_below_1

    belief = _byte_edges(np.random.default_rng(5))
    q = quantise_below_1(belief)
    cells = np.zeros(belief.shape, np.float32)
    for r0, r1, c0, c1 in [(0, 70, 0, 90), (3, 40, 7, 8), (69, 70, 0, 1), (5, 61, 1, 89)]:
        got = np.full(belief.shape, 7, np.uint8)
        kernels.refresh(belief, cells, None, None, got, 90, r0, r1, c0, c1)
        want = np.full(belief.shape, 7, np.uint8)  # the cells outside the box untouched
        want[r0:r1, c0:c1] = q[r0:r1, c0:c1]
        np.testing.assert_array_equal(got, want)


@needs_kernel
def test_compiled_byte_changes_are_numpys():
    # The recording process's two ways of making a record from a box's bytes: the
    # kernel, and numpy's where it is not built. Both against the changes made here.
    from autonomy import kernels
    from autonomy.running_metrics import quantise_below_1
    from missions._belief_sink import numpy_changes

    rng = np.random.default_rng(5)
    q = quantise_below_1(_byte_edges(rng))
    dense = rng.integers(0, 256, q.shape, dtype=np.uint8)
    sparse = q.copy()  # a reader holding the map but for a few cells: a tight box
    sparse[[12, 30, 31], [44, 9, 60]] += 1
    one = q.copy()
    one[69, 89] -= 3
    boxes = [(0, 70, 0, 90), (3, 40, 7, 8), (69, 70, 0, 1), (10, 10, 2, 5), (5, 61, 1, 89)]
    for changes_of in (kernels.byte_changes, numpy_changes):
        for start in (dense, sparse, one, q):
            for r0, r1, c0, c1 in boxes:
                held = start.copy()
                box = (slice(r0, r1), slice(c0, c1))
                expected = q[box] - held[box]  # uint8: modulo 256
                want_held = held.copy()
                want_held[box] = q[box]
                rows, cols = np.nonzero(expected)
                if rows.size:
                    tight = (
                        r0 + rows.min(),
                        r0 + rows.max() + 1,
                        c0 + cols.min(),
                        c0 + cols.max() + 1,
                    )
                    if 4 * (tight[1] - tight[0]) * (tight[3] - tight[2]) > 3 * expected.size:
                        tight = (r0, r1, c0, c1)  # not worth the move
                else:
                    tight = (r0, r0, c0, c0)
                t0, t1, u0, u1 = tight
                n = (t1 - t0) * (u1 - u0)
                changes = np.full(expected.size + 3, 7, np.uint8)  # the 3 past the box stay
                changes[: expected.size] = q[box].ravel()  # the box's bytes, as copied
                got = changes_of(changes, held, 90, r0, r1, c0, c1)
                assert got == tight, changes_of
                np.testing.assert_array_equal(
                    changes[:n], expected[t0 - r0 : t1 - r0, u0 - c0 : u1 - c0].ravel()
                )
                np.testing.assert_array_equal(changes[expected.size :], 7)
                np.testing.assert_array_equal(held, want_held)


@needs_kernel
@pytest.mark.parametrize("rule", ["weighted", "consensus", "confidence_weighted"])
def test_compiled_whole_map_fusion_with_one_news_value_is_numpys(monkeypatch, rule):
    # Every parameter, news values at and beyond the clip's ends, maps within and
    # beyond it, and clips where numpy leaves its output clip out (a monotone rule it
    # proves stays inside) and where it keeps it: the same numbers, to the bit.
    from autonomy.fusion import fuse

    run = _with_and_without(monkeypatch, "fuse_scalar")
    rng = np.random.default_rng(21)
    local = rng.uniform(0.0, 1.0, (31, 47))
    local[0, :6] = [0.0, 1.0, 1e-9, BELIEF_EPS, 1 - BELIEF_EPS, 0.5]
    for k in range(400):
        eps = [1e-6, 1e-3, 0.25, 1e-12][k % 4]
        news = [0.5, 0.0, 1.0, eps, 1 - eps, rng.uniform()][k % 6]
        alpha, rate, s_local, s_sender = rng.uniform([0, 0, 0, 0], [1, 1, 0.5, 0.5])
        if k % 7 == 0:
            alpha, rate = float(k % 2), float(k % 3 == 0)
        kw = {
            "alpha": alpha,
            "consensus_rate": rate,
            "eps": eps,
            "local_error_rate": s_local,
            "sender_error_rate": s_sender,
        }
        expected = run(False, fuse, rule, local, news, **kw)
        np.testing.assert_array_equal(run(True, fuse, rule, local, news, **kw), expected)
        into = local.copy()
        got = run(True, fuse, rule, into, news, out=into, **kw)
        assert got is into
        np.testing.assert_array_equal(into, expected)
