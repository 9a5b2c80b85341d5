import hashlib

import numpy as np
import onnx
import onnxruntime
import pytest
import torch
import yaml

from tests.python.train.conftest import tiny_overrides
from train.core.config import load_config
from train.embedding import export
from train.embedding.model import EmbeddingModel
from train.training.onnx_io import ExportError, read_metadata
from train.training.trainer import train


@pytest.fixture
def real_crop_setup(real_data_root, tmp_path):
    """A tiny untrained model and real val crops (2 tiles, cached in tmp)."""
    config = load_config(None, tiny_overrides(real_data_root, tmp_path / "cache")
                         + ["data.tile_gsd_m=0.9", "data.downsample=2", "data.footprint_m=115.2"])
    torch.manual_seed(0)
    images, maps = export.parity_views(config, count=8, val_tiles=2)
    return config, EmbeddingModel.build(config), {"image": images, "map": maps}


def test_export_matches_torch_on_real_crops(real_crop_setup, tmp_path):
    config, model, views = real_crop_setup
    out = tmp_path / "models"
    card = export.export_models(model, config, out, views)
    for name, filename in export.BRANCHES.items():
        path = out / filename
        graph = onnx.load(str(path)).graph
        assert [i.name for i in graph.input] == [name]
        assert [o.name for o in graph.output] == ["descriptor"]
        assert "Identity" not in {node.op_type for node in graph.node}
        session = onnxruntime.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        for batch in (1, 5):  # dynamic batch axis
            descriptor = session.run(None, {name: views[name][:batch].numpy()})[0]
            assert descriptor.shape == (batch, 16) and descriptor.dtype == np.float32
            np.testing.assert_allclose(np.linalg.norm(descriptor, axis=1), 32, rtol=1e-5)
        assert card["onnx"][name]["parity_max_abs_diff"] <= 1e-4
        assert card["onnx"][name]["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    metadata = {name: read_metadata(out / filename) for name, filename in export.BRANCHES.items()}
    for name in export.BRANCHES:
        assert metadata[name]["aerloc.branch"] == name
        assert (metadata[name]["aerloc.input_px"], metadata[name]["aerloc.embedding_dim"],
                metadata[name]["aerloc.radius"], metadata[name]["aerloc.footprint_m"]) == ("16", "16", "32", "115.2")
        assert float(metadata[name]["aerloc.metres_per_pixel"]) == pytest.approx(115.2 / 16)
        assert metadata[name]["aerloc.channel_order"] == "RGB"
        assert [float(v) for v in metadata[name]["aerloc.mean"].split(",")] == config["model"][name]["mean"]
    # One version for the pair; the image model names the map file it goes with.
    assert metadata["image"]["aerloc.model_version"] == metadata["map"]["aerloc.model_version"] \
        == card["model_version"]
    assert metadata["image"]["aerloc.map_model_sha256"] == card["onnx"]["map"]["sha256"]
    saved = yaml.safe_load((out / export.MODEL_YAML).read_text())
    assert (saved["input_px"], saved["footprint_m"], saved["radius"], saved["embedding_dim"]) \
        == (16, 115.2, 32.0, 16)
    assert saved["gsd_m"] == pytest.approx(115.2 / 16)
    assert saved["training_config"] == config


def test_a_map_branch_that_turns_with_the_map_exports_its_turns(real_crop_setup, tmp_path):
    config, _, views = real_crop_setup
    config["model"]["map"]["quarter_turns"] = {"invariant": 4, "sign": 2}
    torch.manual_seed(0)
    model = EmbeddingModel.build(config)
    out = tmp_path / "models"
    card = export.export_models(model, config, out, views)
    assert card["onnx"]["map"]["parity_max_abs_diff"] <= 1e-4
    assert read_metadata(out / "map.onnx")["aerloc.quarter_turns"] == "invariant=4,sign=2"
    assert "aerloc.quarter_turns" not in read_metadata(out / "image.onnx")
    # The exported graph turns its descriptor with the crop, for any batch size.
    session = onnxruntime.InferenceSession(str(out / "map.onnx"), providers=["CPUExecutionProvider"])
    crops = views["map"][:3].numpy()
    turned = np.ascontiguousarray(np.rot90(crops, -1, axes=(2, 3)))
    desc, desc_turned = (session.run(None, {"map": batch})[0] for batch in (crops, turned))
    np.testing.assert_allclose(desc_turned[:, :4], desc[:, :4], atol=1e-3)
    np.testing.assert_allclose(desc_turned[:, 4:6], -desc[:, 4:6], atol=1e-3)
    np.testing.assert_allclose(desc_turned[:, 6::2], -desc[:, 7::2], atol=1e-3)


def test_induced_mismatch_fails_and_leaves_no_file(real_crop_setup, tmp_path, monkeypatch):
    config, model, views = real_crop_setup
    exact = export.onnx_descriptors
    monkeypatch.setattr(export, "onnx_descriptors",
                        lambda path, name, v: exact(path, name, v) + 1e-3)
    out = tmp_path / "models"
    with pytest.raises(ExportError, match="max abs diff"):
        export.export_models(model, config, out, views)
    assert list(out.iterdir()) == []


def test_an_int8_branch_that_moves_z_beyond_its_tolerance_is_refused_and_leaves_no_file(
        real_crop_setup, tmp_path):
    config, model, views = real_crop_setup
    calibration = export.calibration_maps(config, 8, train_tiles=2)
    card = export.export_models(model, config, tmp_path / "kept", views, map_calibration=calibration)
    moved = card["onnx"]["map"]["quantised"]["dz_median"]
    out = tmp_path / "models"
    with pytest.raises(ExportError, match=r"int8 map branch: median \|Δz\| .* > "):
        export.export_models(model, config, out, views, map_calibration=calibration,
                             int8_tolerance=moved / 2)
    assert list(out.iterdir()) == []


def test_cli_exports_a_trained_run_and_rejects_bad_input(tiny_config, tmp_path, capsys):
    run = tmp_path / "run"
    last = train(tiny_config, run)
    assert int(last["step"]) == 4 and last["val_top1"] != ""
    out = tmp_path / "models"
    export.main(["--run", str(run), "--out", str(out)])
    assert {p.name for p in out.iterdir()} == {"image.onnx", "map.onnx", "map_fp32.onnx", "model.yaml"}
    card = yaml.safe_load((out / "model.yaml").read_text())
    assert card["trained_steps"] == 4
    # map.onnx, what grids are built with, is the int8 branch; the image model names it, and the
    # card names the float branch it was quantised from.
    ops = {name: {node.op_type for node in onnx.load(str(out / name)).graph.node}
           for name in ("map.onnx", "map_fp32.onnx")}
    assert {"QuantizeLinear", "DequantizeLinear"} <= ops["map.onnx"]
    assert not {"QuantizeLinear", "DequantizeLinear"} & ops["map_fp32.onnx"]
    sha = {name: hashlib.sha256((out / name).read_bytes()).hexdigest() for name in ("map.onnx", "map_fp32.onnx")}
    assert read_metadata(out / "image.onnx")["aerloc.map_model_sha256"] == sha["map.onnx"] == card["onnx"]["map"]["sha256"]
    quantised = card["onnx"]["map"]["quantised"]
    assert quantised["from"] == "map_fp32.onnx" and quantised["from_sha256"] == sha["map_fp32.onnx"]
    assert 0 < quantised["dz_median"] <= quantised["dz_max"] and quantised["dz_median"] <= 0.5
    aerloc_keys = lambda name: {k: v for k, v in read_metadata(out / name).items() if k.startswith("aerloc.")}  # noqa: E731
    assert aerloc_keys("map.onnx") == aerloc_keys("map_fp32.onnx") and aerloc_keys("map.onnx")["aerloc.branch"] == "map"
    # The quantised branch is a function of the float one and the seeded train crops.
    again = tmp_path / "again"
    export.main(["--run", str(run), "--out", str(again)])
    assert (again / "map.onnx").read_bytes() == (out / "map.onnx").read_bytes()

    # A float export over it leaves no float file that is not its map.onnx.
    float_branch = (out / "map_fp32.onnx").read_bytes()
    export.main(["--run", str(run), "--out", str(out), "--calibration-places", "0"])
    assert {p.name for p in out.iterdir()} == {"image.onnx", "map.onnx", "model.yaml"}
    assert (out / "map.onnx").read_bytes() == float_branch
    with pytest.raises(SystemExit, match="export: error: --calibration-places must be ≥ 0"):
        export.main(["--run", str(run), "--out", str(out), "--calibration-places", "-1"])

    with pytest.raises(SystemExit, match="export: error: run directory .* does not exist"):
        export.main(["--run", str(tmp_path / "missing")])
    (run / "checkpoint.pt").unlink()
    with pytest.raises(SystemExit, match="export: error: .*checkpoint.pt is missing"):
        export.main(["--run", str(run), "--out", str(out)])
