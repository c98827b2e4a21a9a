"""Whole files or none: written beside, renamed onto."""

import numpy as np
import pytest

from missions import atomic


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "summary.json"
    path.write_text("old", encoding="utf-8")
    with pytest.raises(RuntimeError), atomic.replacing(path) as tmp:
        tmp.write_text("half", encoding="utf-8")
        raise RuntimeError("the disk is full")
    assert path.read_text(encoding="utf-8") == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]


def test_writers_that_go_by_the_suffix_still_write_the_right_format(tmp_path):
    path = tmp_path / "belief_final.npz"
    with atomic.replacing(path) as tmp:
        assert tmp.suffix == ".npz" and tmp.parent == tmp_path
        np.savez_compressed(tmp, a=np.arange(3))
    with np.load(path) as npz:
        assert npz["a"].tolist() == [0, 1, 2]
    atomic.write_text(tmp_path / "table.md", "| a |\n")
    assert (tmp_path / "table.md").read_text(encoding="utf-8") == "| a |\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["belief_final.npz", "table.md"]
