import math
from pathlib import Path

import numpy as np
import onnxruntime
import pytest
import torch
import yaml

from train.area import load_area
from train.geometry import render_views
from train.grid import compute_grid, main, node_lattice, sha256
from train.gridfile import read_grid

AREA_DIR = Path(__file__).resolve().parents[3] / "demo"


class TinyMapNet(torch.nn.Module):
    """Small enough to export in a second, and sensitive to position and orientation."""

    def __init__(self):
        super().__init__()
        torch.manual_seed(0)
        self.features = torch.nn.Sequential(torch.nn.Conv2d(3, 8, 5, stride=4), torch.nn.ReLU(), torch.nn.Flatten())
        self.project = torch.nn.LazyLinear(16)

    def forward(self, x):
        return torch.nn.functional.normalize(self.project(self.features(x / 255.0)), dim=1) * 32


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    directory = tmp_path_factory.mktemp("models")
    net = TinyMapNet()
    example = torch.zeros(2, 3, 32, 32)
    net(example)
    torch.onnx.export(net, example, directory / "map.onnx", dynamo=False, opset_version=17, input_names=["map"],
                      output_names=["descriptor"], dynamic_axes={"map": {0: "n"}, "descriptor": {0: "n"}})
    (directory / "model.yaml").write_text(yaml.safe_dump({"footprint_m": 115.2, "input_px": 32, "radius": 32.0}))
    return directory


def test_node_lattice_is_centred():
    assert node_lattice(100.0, 30.0) == (4, 5.0)
    assert node_lattice(90.0, 30.0) == (4, 0.0)


def test_grid_holds_the_map_branch_descriptor_of_every_node_and_orientation(models):
    area = load_area(AREA_DIR)
    session = onnxruntime.InferenceSession(str(models / "map.onnx"))
    grid = compute_grid(area, session, 115.2, 32, 32.0, spacing=200.0, orientations=8, progress=False)
    assert grid.descriptors.shape == (9, 9, 8, 16)
    raster, transform = area.raster("map", factor=4)  # 115.2 m / 32 px ≈ 3.6 m ≈ 4 × 0.9 m
    for i, j, k in [(0, 0, 0), (4, 7, 3), (8, 8, 7)]:
        x, y = grid.node_position(i, j)
        view = render_views(raster, transform, x, y, k * 2 * math.pi / 8, 115.2, 32)
        (expected,) = session.run(None, {"map": view.numpy()})
        np.testing.assert_allclose(grid.descriptors[j, i, k], expected[0], atol=1e-5)
    assert np.linalg.norm(grid.descriptors, axis=-1) == pytest.approx(32.0, abs=1e-3)


def test_tool_writes_a_grid_with_the_model_hash(models, tmp_path):
    out = tmp_path / "grid.bin"
    assert main(["--area", str(AREA_DIR), "--models", str(models), "--spacing", "400", "--out", str(out),
                 "--dtype", "float16"]) == 0
    grid = read_grid(out)
    assert grid.crs == "EPSG:32618" and len(grid.model_hash) == 64 and grid.descriptors.shape[1:] == (5, 8, 16)


def test_missing_model_is_a_one_line_error(tmp_path, capsys):
    assert main(["--area", str(AREA_DIR), "--models", str(tmp_path), "--out", str(tmp_path / "g.bin")]) == 1
    assert "no model description" in capsys.readouterr().err
    assert not (tmp_path / "g.bin").exists()


def test_shipped_demo_grid_was_made_by_the_shipped_map_model():
    # A retrained model without a recomputed grid would localise against stale descriptors.
    models = AREA_DIR.parent / "models"
    grid = read_grid(AREA_DIR / "grid.bin")
    assert grid.model_hash == sha256(models / "map.onnx")
    description = yaml.safe_load((models / "model.yaml").read_text())
    assert (grid.footprint_m, grid.input_px) == (description["footprint_m"], description["input_px"])
