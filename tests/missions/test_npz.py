"""The fast ``.npz`` writer: what np.load reads back is what was written."""

import zipfile
import zlib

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


class _Counting:
    """A deflate library that counts the compressors it makes (delegating to zlib's
    interface of ``library``)."""

    def __init__(self, library):
        self.library, self.made = library, 0
        self.DEFLATED = library.DEFLATED

    def compressobj(self, *args):
        self.made += 1
        return self.library.compressobj(*args)


def test_isa_l_deflates_every_entry_where_installed(tmp_path, monkeypatch):
    from missions import npz

    assert npz._isal is not None  # a dependency on this platform
    spy = _Counting(npz._isal)
    monkeypatch.setattr(npz, "_isal", spy)
    arrays = {
        "belief": np.random.default_rng(1).uniform(size=(3, 50, 50)),
        "flag": np.ones(7, bool),
    }
    save_npz(tmp_path / "maps.npz", **arrays)
    assert spy.made == len(arrays)
    with zipfile.ZipFile(tmp_path / "maps.npz") as zf:
        assert zf.testzip() is None  # every entry's CRC matches its inflated bytes
    with np.load(tmp_path / "maps.npz") as z:
        for name, value in arrays.items():
            np.testing.assert_array_equal(z[name], value)


def test_without_isa_l_zlib_writes_the_same_arrays(tmp_path, monkeypatch):
    from missions import npz

    monkeypatch.setattr(npz, "_isal", None)
    belief = np.random.default_rng(2).uniform(size=(2, 30, 30))
    save_npz(tmp_path / "maps.npz", belief=belief)
    with np.load(tmp_path / "maps.npz") as z:
        np.testing.assert_array_equal(z["belief"], belief)


def test_an_entry_without_zipfiles_compressor_is_left_to_zlib():
    from missions import npz

    class Entry:
        pass

    entry = Entry()
    spy = _Counting(zlib)
    npz._deflate_with(spy, entry)
    assert spy.made == 0 and not hasattr(entry, "_compressor")
