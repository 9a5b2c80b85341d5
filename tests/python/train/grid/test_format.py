import math
import struct

import numpy as np
import pytest

from train.grid.format import DescriptorGrid, GridFormatError, HEADER_BYTES, main, read_grid, write_grid


def linear_grid(width=5, height=4, orientations=8, dim=3):
    """Descriptor components linear in (i, j) and in the orientation index, so trilinear
    interpolation must reproduce them exactly away from the yaw wrap."""
    j, i, k = np.meshgrid(np.arange(height), np.arange(width), np.arange(orientations), indexing="ij")
    values = np.stack([i * 1.0, j * 2.0, k * 0.5], -1)[..., :dim].astype(np.float32)
    return DescriptorGrid(values, origin=(500.0, 2000.0), spacing=10.0, footprint_m=115.2, radius=32.0,
                          input_px=64, crs="EPSG:32618", model_hash="ab" * 32)


@pytest.mark.parametrize("dtype", ["float32", "float16"])
def test_round_trip(tmp_path, dtype):
    grid = linear_grid()
    write_grid(grid, tmp_path / "g.bin", dtype)
    loaded = read_grid(tmp_path / "g.bin")
    np.testing.assert_array_equal(loaded.descriptors, grid.descriptors)  # small integers: exact in half too
    assert (loaded.origin, loaded.spacing, loaded.crs, loaded.model_hash, loaded.input_px) == \
        (grid.origin, grid.spacing, grid.crs, grid.model_hash, grid.input_px)
    assert (tmp_path / "g.bin").stat().st_size == HEADER_BYTES + grid.descriptors.size * (4 if dtype == "float32" else 2)


def test_int8_round_trip_is_within_half_a_step(tmp_path):
    rng = np.random.default_rng(0)
    values = rng.normal(size=(4, 5, 8, 16))
    values = (32 * values / np.linalg.norm(values, axis=-1, keepdims=True)).astype(np.float32)
    grid = DescriptorGrid(values, (0.0, 0.0), 10.0, 115.2, 32.0, 64, "EPSG:32618")
    write_grid(grid, tmp_path / "g.bin", "int8")
    loaded = read_grid(tmp_path / "g.bin")
    step = 32.0 / 127
    assert np.abs(loaded.descriptors - values).max() <= step / 2 + 1e-6
    assert np.abs(loaded.descriptors - values).max() > 0  # it is quantised, not stored exactly
    assert np.allclose(loaded.descriptors / step, np.rint(loaded.descriptors / step), atol=1e-4)
    assert (tmp_path / "g.bin").stat().st_size == HEADER_BYTES + values.size


def test_int8_without_a_quant_scale_is_rejected(tmp_path):
    path = tmp_path / "g.bin"
    write_grid(linear_grid(), path, "int8")
    raw = path.read_bytes()
    path.write_bytes(raw[:304] + struct.pack("<d", 0.0) + raw[312:])
    with pytest.raises(GridFormatError, match="quant_scale"):
        read_grid(path)


def test_unknown_dtype_name_is_refused(tmp_path):
    with pytest.raises(ValueError, match="unknown grid element type"):
        write_grid(linear_grid(), tmp_path / "g.bin", "int4")


def test_interpolation_is_trilinear():
    grid = linear_grid()
    x, y = grid.node_position(1.25, 2.5)
    yaw = 3.5 * 2 * math.pi / 8  # between bins 3 and 4
    assert grid.interpolate(x, y, yaw) == pytest.approx([1.25, 5.0, 1.75])


def test_yaw_wraps_from_the_last_bin_into_the_first():
    grid = linear_grid()
    x, y = grid.node_position(0, 0)
    # Half way between bin 7 (value 3.5) and bin 0 (value 0): either side of ±pi gives the same
    halfway = 7.5 * 2 * math.pi / 8
    assert grid.interpolate(x, y, halfway)[2] == pytest.approx(1.75)
    assert grid.interpolate(x, y, halfway - 2 * math.pi)[2] == pytest.approx(1.75)


def test_outside_the_nodes_is_none():
    grid = linear_grid()
    x, y = grid.node_position(4, 3)
    assert grid.interpolate(x, y, 0.0) is not None
    assert grid.interpolate(x + 0.01, y, 0.0) is None
    assert grid.interpolate(x, y + 40, 0.0) is None


def test_write_is_atomic(tmp_path):
    path = tmp_path / "g.bin"
    write_grid(linear_grid(), path)
    assert [p.name for p in tmp_path.iterdir()] == ["g.bin"]


@pytest.mark.parametrize("damage, message", [
    (lambda raw: b"NOTAGRID" + raw[8:], "bad magic"),
    (lambda raw: raw[:-4], "size"),
    (lambda raw: raw[:-1] + bytes([raw[-1] ^ 1]), "checksum"),
    (lambda raw: raw[:32] + struct.pack("<I", 7) + raw[36:], "element type"),
    (lambda raw: raw[:100], "too short"),
])
def test_damaged_files_are_rejected(tmp_path, damage, message):
    path = tmp_path / "g.bin"
    write_grid(linear_grid(), path)
    path.write_bytes(damage(path.read_bytes()))
    with pytest.raises(GridFormatError, match=message):
        read_grid(path)


REPO = __import__("pathlib").Path(__file__).resolve().parents[4]


def test_cli_accepts_the_shipped_demo_grid_with_the_shipped_models(capsys):
    assert main([str(REPO / "demo" / "grid.bin"), "--models", str(REPO / "models")]) == 0
    assert "EPSG:32618" in capsys.readouterr().out


@pytest.mark.parametrize("change, message", [
    (lambda g: setattr(g, "model_hash", "cd" * 32), "another map model"),
    (lambda g: setattr(g, "descriptors", g.descriptors[..., :8]), "dimension 8"),
    (lambda g: setattr(g, "footprint_m", 200.0), "200 m footprint"),
])
def test_cli_refuses_a_grid_the_models_cannot_use(tmp_path, capsys, change, message):
    grid = read_grid(REPO / "demo" / "grid.bin")
    change(grid)
    write_grid(grid, tmp_path / "g.bin", "int8")
    assert main([str(tmp_path / "g.bin"), "--models", str(REPO / "models")]) == 1
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_cli_reports_a_damaged_file(tmp_path, capsys):
    (tmp_path / "g.bin").write_bytes(b"AERLGRID" + bytes(600))
    assert main([str(tmp_path / "g.bin")]) == 1
    assert "train.gridfile:" in capsys.readouterr().err
