"""What the grid build's tests share: a tiny map network exported to ONNX and the demo's map."""
from pathlib import Path

import onnx
import pytest
import torch

from train.core.raster import MapRaster
from train.embedding.quarter_turn import METADATA_KEY, QuarterTurns, turn_crops
from train.sim.area import load_area

AREA_DIR = Path(__file__).resolve().parents[4] / "demo"


class TinyMapNet(torch.nn.Module):
    """Small enough to export in a second, and sensitive to position and orientation."""

    def __init__(self):
        super().__init__()
        torch.manual_seed(0)
        self.features = torch.nn.Sequential(torch.nn.Conv2d(3, 8, 5, stride=4), torch.nn.ReLU(), torch.nn.Flatten())
        self.project = torch.nn.LazyLinear(16)

    def forward(self, x):
        return torch.nn.functional.normalize(self.project(self.features(x / 255.0)), dim=1) * 32


class TinyTurningMapNet(TinyMapNet):
    """TinyMapNet whose descriptor turns with the crop (train.embedding.quarter_turn)."""

    turns = QuarterTurns(16, invariant=4, sign=2)

    def forward(self, x):
        h = self.project(self.features(torch.cat([turn_crops(x, k) for k in range(4)]) / 255.0))
        return torch.nn.functional.normalize(self.turns.project(h.unflatten(0, (4, -1))), dim=1) * 32


def export_tiny(net: torch.nn.Module, directory, metadata: dict):
    example = torch.zeros(2, 3, 32, 32)
    net(example)
    path = directory / "map.onnx"
    torch.onnx.export(net, example, path, dynamo=False, opset_version=17, input_names=["map"],
                      output_names=["descriptor"], dynamic_axes={"map": {0: "n"}, "descriptor": {0: "n"}})
    model = onnx.load(str(path))
    onnx.helper.set_model_props(model, {"aerloc.footprint_m": "115.2", "aerloc.input_px": "32",
                                        "aerloc.radius": "32", "aerloc.embedding_dim": "16"} | metadata)
    onnx.save(model, str(path))
    return directory


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    return export_tiny(TinyMapNet(), tmp_path_factory.mktemp("models"), {})


@pytest.fixture(scope="module")
def turning_models(tmp_path_factory):
    return export_tiny(TinyTurningMapNet(), tmp_path_factory.mktemp("turning_models"),
                       {METADATA_KEY: TinyTurningMapNet.turns.metadata()})


@pytest.fixture(scope="module")
def demo_map():
    area = load_area(AREA_DIR)
    return MapRaster(area.map, area.transform, area.crs)
