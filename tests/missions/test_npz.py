"""The fast ``.npz`` writer: what np.load reads back is what was written."""

import zipfile

import numpy as np
import pytest

from missions.npz import save_npz


def test_arrays_of_every_kind_a_run_writes_come_back_equal(tmp_path):
    rng = np.random.default_rng(0)
    arrays = {
        "belief": rng.uniform(size=(4, 40, 40)),
        "observed": rng.uniform(size=(4, 40, 40)) > 0.5,
        "truth": rng.integers(0, 2, (40, 40), dtype=np.uint8),
        "strided": rng.uniform(size=(40, 40))[::3, 1::2],  # not contiguous
    }
    path = tmp_path / "maps.npz"
    save_npz(path, **arrays)
    with np.load(path) as z:
        assert sorted(z.files) == sorted(arrays)
        for name, value in arrays.items():
            assert z[name].dtype == value.dtype
            np.testing.assert_array_equal(z[name], value)


def test_it_is_compressed_and_holds_no_pickles(tmp_path):
    path = tmp_path / "maps.npz"
    save_npz(path, half=np.full((200, 200), 0.5))
    with zipfile.ZipFile(path) as zf:
        (info,) = zf.infolist()
        assert info.compress_type == zipfile.ZIP_DEFLATED
        assert info.compress_size < info.file_size / 50
    with pytest.raises(ValueError, match="pickle"):
        save_npz(tmp_path / "objects.npz", objects=np.array([{}, None], dtype=object))
