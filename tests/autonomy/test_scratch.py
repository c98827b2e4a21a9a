import numpy as np

from autonomy.scratch import Scratch


def test_planes_are_reused_for_a_purpose_and_never_shared_between_purposes():
    s = Scratch()
    a, b = s.planes("metrics", np.float32, 2, (30, 40))
    assert a.shape == b.shape == (30, 40) and a.dtype == np.float32
    assert a.flags.c_contiguous and not np.shares_memory(a, b)
    again = s.planes("metrics", np.float32, 2, (30, 40))
    assert np.shares_memory(again[0], a)  # the same memory: no allocation per call
    small = s.planes("metrics", np.float32, 1, (10, 10))[0]
    assert np.shares_memory(small, a)  # a smaller shape fits in the same planes
    (other,) = s.planes("ig-screen", np.float32, 1, (30, 40))
    assert not np.shares_memory(other, a)
    (wide,) = s.planes("metrics", np.float64, 1, (30, 40))
    assert wide.dtype == np.float64 and not np.shares_memory(wide, a)


def test_growing_a_purpose_drops_every_view_of_its_old_planes():
    s = Scratch()
    (small,) = s.planes("p", np.float64, 1, (4, 4))
    big = s.planes("p", np.float64, 3, (100, 100))
    assert len(big) == 3 and all(x.shape == (100, 100) for x in big)
    (small_again,) = s.planes("p", np.float64, 1, (4, 4))
    assert not np.shares_memory(small_again, small)  # the old buffer is not handed out
    assert np.shares_memory(small_again, big[0])


def test_a_dtype_or_shape_spelt_another_way_gets_the_same_planes():
    s = Scratch()
    (a,) = s.planes("p", np.float32, 1, (6, 7))
    (b,) = s.planes("p", np.dtype("float32"), 1, [6, 7])  # type: ignore[arg-type]
    (c,) = s.planes("p", "float32", 1, (np.int64(6), np.int64(7)))  # type: ignore[arg-type]
    assert a.shape == b.shape == c.shape == (6, 7) and b.dtype == c.dtype == np.float32
    assert np.shares_memory(a, b) and np.shares_memory(a, c)
    s.planes("p", "float32", 1, (50, 50))  # grows the purpose's planes
    (d,) = s.planes("p", np.float32, 1, (6, 7))
    assert not np.shares_memory(d, a)  # no view of the old planes under any spelling
