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


def sphere_grid() -> DescriptorGrid:
    """Random descriptors on the radius-32 sphere, as the map branch writes them."""
    values = np.random.default_rng(0).normal(size=(4, 5, 8, 16))
    values = (32 * values / np.linalg.norm(values, axis=-1, keepdims=True)).astype(np.float32)
    return DescriptorGrid(values, (0.0, 0.0), 10.0, 115.2, 32.0, 64, "EPSG:32618")


def test_int8_round_trip_is_within_half_a_step(tmp_path):
    grid = sphere_grid()
    values = grid.descriptors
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


def test_int4_round_trip_is_within_half_a_step_or_clamped(tmp_path):
    grid = sphere_grid()
    values = grid.descriptors
    write_grid(grid, tmp_path / "g.bin", "int4")
    loaded = read_grid(tmp_path / "g.bin")
    step = 0.3 * 32.0 / math.sqrt(16)  # 0.3 of a component's spread on the sphere
    inside = np.abs(values) <= 7 * step
    assert 0 < np.abs(loaded.descriptors - values)[inside].max() <= step / 2 + 1e-5
    assert 0 < (~inside).sum() < 0.05 * values.size  # a few components beyond ±7 steps (2.1 spreads), clamped
    np.testing.assert_allclose(loaded.descriptors[~inside], 7 * step * np.sign(values[~inside]), rtol=1e-6)
    assert (tmp_path / "g.bin").stat().st_size == HEADER_BYTES + values.size // 2


def test_int4_packs_two_components_a_byte_low_nibble_first(tmp_path):
    step = 0.3 * 32.0 / math.sqrt(2)
    values = np.array([3 * step, -2 * step], np.float32).reshape(1, 1, 1, 2)
    write_grid(DescriptorGrid(values, (0.0, 0.0), 10.0, 115.2, 32.0, 64, "EPSG:32618"), tmp_path / "g.bin", "int4")
    raw = (tmp_path / "g.bin").read_bytes()
    assert raw[HEADER_BYTES:] == bytes([0x03 | (0xE << 4)])  # 3, then −2 as 4-bit two's complement
    assert struct.unpack_from("<d", raw, 304)[0] == pytest.approx(step)


def test_int4_needs_an_even_dimension(tmp_path):
    with pytest.raises(ValueError, match="even descriptor dimension"):
        write_grid(linear_grid(dim=3), tmp_path / "g.bin", "int4")
    path = tmp_path / "odd.bin"
    write_grid(linear_grid(dim=3), path, "int8")
    raw = bytearray(path.read_bytes())
    raw[32:36] = struct.pack("<I", 4)
    path.write_bytes(bytes(raw))
    with pytest.raises(GridFormatError, match="even D"):
        read_grid(path)


def test_unknown_dtype_name_is_refused(tmp_path):
    with pytest.raises(ValueError, match="unknown grid element type"):
        write_grid(linear_grid(), tmp_path / "g.bin", "int2")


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


def test_cli_re_encodes_a_grid_and_keeps_its_header(tmp_path, capsys):
    source = tmp_path / "g8.bin"
    values = np.random.default_rng(2).normal(0, 8, size=(3, 4, 8, 16)).astype(np.float32)
    write_grid(DescriptorGrid(values, (10.0, 20.0), 40.0, 115.2, 32.0, 64, "EPSG:32618", "ab" * 32), source, "int8")
    assert main([str(source), "--dtype", "int4", "--out", str(tmp_path / "g4.bin")]) == 0
    assert "re-encoded as int4" in capsys.readouterr().out
    eight, four = read_grid(source), read_grid(tmp_path / "g4.bin")
    assert (four.origin, four.spacing, four.crs, four.model_hash, four.footprint_m) == \
        (eight.origin, eight.spacing, eight.crs, eight.model_hash, eight.footprint_m)
    step = 0.3 * 32.0 / 4
    inside = np.abs(eight.descriptors) <= 7 * step
    assert np.abs(four.descriptors - eight.descriptors)[inside].max() <= step / 2 + 1e-5
    assert (tmp_path / "g4.bin").stat().st_size == HEADER_BYTES + values.size // 2


def test_cli_never_re_encodes_over_its_input(tmp_path, capsys):
    path = tmp_path / "g.bin"
    write_grid(linear_grid(), path, "int8")
    before = path.read_bytes()
    with pytest.raises(SystemExit):
        main([str(path), "--dtype", "float16", "--out", str(path)])
    assert "is the input grid" in capsys.readouterr().err
    assert path.read_bytes() == before
    with pytest.raises(SystemExit):
        main([str(path), "--dtype", "int4"])  # no --out


def test_cli_refuses_int4_of_an_odd_dimension_and_writes_nothing(tmp_path, capsys):
    write_grid(linear_grid(dim=3), tmp_path / "g.bin")
    assert main([str(tmp_path / "g.bin"), "--dtype", "int4", "--out", str(tmp_path / "g4.bin")]) == 1
    assert "even descriptor dimension" in capsys.readouterr().err
    assert [p.name for p in tmp_path.iterdir()] == ["g.bin"]
