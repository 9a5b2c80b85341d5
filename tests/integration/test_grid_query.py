"""A grid written by Python reads the same in C++: aerloc_grid_query interpolates exactly as
train.gridfile does."""
import math
import subprocess

import numpy as np
import pytest

from train.grid.format import DescriptorGrid, read_grid, write_grid


def random_grid(seed=0):
    rng = np.random.default_rng(seed)
    descriptors = rng.normal(size=(6, 7, 8, 16)).astype(np.float32)
    return DescriptorGrid(descriptors, origin=(583000.0, 4507000.0), spacing=25.0, footprint_m=115.2, radius=32.0,
                          input_px=64, crs="EPSG:32618", model_hash="0" * 64)


@pytest.mark.parametrize("dtype", ["float32", "float16", "int8", "int4"])
def test_cpp_interpolation_matches_python(executable, tmp_path, dtype):
    grid = random_grid()
    path = tmp_path / "grid.bin"
    write_grid(grid, path, dtype)
    reference = read_grid(path)  # includes the float16 rounding or the int8 / int4 quantisation
    rng = np.random.default_rng(1)
    queries = [(583000.0 + rng.uniform(0, 150), 4507000.0 - rng.uniform(0, 125), rng.uniform(-2 * math.pi, 2 * math.pi))
               for _ in range(40)]
    queries += [grid.node_position(6, 5) + (7 * math.pi / 4 + 0.3,), grid.node_position(0, 0) + (-1e-9,)]
    arguments = [f"{v:.10f}" for query in queries for v in query]
    out = subprocess.run([str(executable("aerloc_grid_query")), str(path), *arguments], capture_output=True,
                         text=True, check=True).stdout.splitlines()
    assert len(out) == len(queries)
    for (x, y, yaw), line in zip(queries, out):
        np.testing.assert_allclose([float(v) for v in line.split()], reference.interpolate(x, y, yaw), atol=2e-5)


def test_outside_queries_say_so(executable, tmp_path):
    path = tmp_path / "grid.bin"
    write_grid(random_grid(), path)
    out = subprocess.run([str(executable("aerloc_grid_query")), str(path), "582990", "4507000", "0"],
                         capture_output=True, text=True, check=True).stdout
    assert out.strip() == "outside"


def test_corrupt_grid_is_a_one_line_error(executable, tmp_path):
    path = tmp_path / "grid.bin"
    write_grid(random_grid(), path)
    raw = bytearray(path.read_bytes())
    raw[-1] ^= 0xFF
    path.write_bytes(bytes(raw))
    result = subprocess.run([str(executable("aerloc_grid_query")), str(path), "583000", "4507000", "0"],
                            capture_output=True, text=True)
    assert result.returncode != 0
    assert "grid.bin" in result.stderr and len(result.stderr.strip().splitlines()) == 1
