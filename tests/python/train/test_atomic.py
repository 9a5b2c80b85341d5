import numpy as np
import pytest

from train.atomic import atomic_path, write_text


def test_success_replaces_target_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "summary.json"
    target.write_text("old")
    write_text(target, "new")
    assert target.read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]


def test_failure_keeps_previous_target_and_removes_temporary(tmp_path):
    target = tmp_path / "grid.bin"
    target.write_bytes(b"previous")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"half")
            raise RuntimeError("interrupted")
    assert target.read_bytes() == b"previous"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["grid.bin"]


def test_temporary_keeps_suffix_for_writers_that_choose_format_by_name(tmp_path):
    target = tmp_path / "tracks.npz"
    with atomic_path(target) as tmp:
        assert tmp.suffix == ".npz"
        np.savez_compressed(tmp, a=np.arange(3))
    assert np.load(target)["a"].tolist() == [0, 1, 2]
