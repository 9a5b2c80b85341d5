import os
import signal

import numpy as np
import pytest

from train.core.atomic import atomic_path, check_output, write_text
from train.core.interrupt import Interrupted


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


@pytest.mark.parametrize("kind, words", [("symlink", "a symbolic link"), ("fifo", "a FIFO"), ("directory", "a directory")])
def test_an_existing_target_that_is_not_a_regular_file_is_refused_untouched(tmp_path, kind, words):
    target = tmp_path / "out.bin"
    if kind == "symlink":
        (tmp_path / "elsewhere").write_text("keep me")
        target.symlink_to(tmp_path / "elsewhere")
    elif kind == "fifo":
        os.mkfifo(target)
    else:
        target.mkdir()
    with pytest.raises(FileExistsError, match=f"exists and is {words}: refusing to replace it"):
        write_text(target, "new")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["out.bin"] + (["elsewhere"] if kind == "symlink" else []))
    if kind == "symlink":
        assert target.is_symlink() and (tmp_path / "elsewhere").read_text() == "keep me"


def test_a_target_that_is_an_input_is_refused(tmp_path):
    source = tmp_path / "map.tif"
    source.write_bytes(b"map")
    os.link(source, tmp_path / "link.tif")
    for target in (source, tmp_path / "." / "map.tif", tmp_path / "link.tif"):
        with pytest.raises(FileExistsError, match="is the same file as the input"):
            check_output(target, [tmp_path / "other.onnx", source])
    check_output(tmp_path / "new.bin", [source])  # a new file: nothing to destroy
    assert source.read_bytes() == b"map"


def test_a_signal_while_writing_removes_the_temporary_and_renames_nothing(tmp_path):
    target = tmp_path / "grid.bin"
    with pytest.raises(Interrupted):
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"half")
            raise Interrupted(signal.SIGTERM)
    assert list(tmp_path.iterdir()) == []
