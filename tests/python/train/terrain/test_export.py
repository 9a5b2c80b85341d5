"""train.terrain.export: the ONNX contract, packed canvases and the evaluate subcommand."""
import json

import numpy as np
import onnx
import pytest
import torch

from tests.python.train.terrain.conftest import write_terrain_tiles
from train.core.config import CONFIG_DIR, save_config
from train.evaluation import evaluate
from train.terrain.classes import CLASSES
from train.terrain.export import canvas_predictions, export_run, onnx_probabilities, patch_canvases
from train.terrain.network import TerrainNet, TerrainProbabilities
from train.terrain.task import TASK
from train.training.onnx_io import ExportError, load_run
from train.training.task import load_task_config
from train.training.trainer import train


def test_export_writes_the_contract_and_matches_torch(skeleton, tmp_path):
    run = tmp_path / "run"
    train(skeleton, run)
    card = export_run(run, tmp_path / "models", parity_crops=4)
    path = tmp_path / "models" / "terrain.onnx"
    model = onnx.load(str(path))
    onnx.checker.check_model(model)
    assert not [n for n in model.graph.node if n.op_type == "Identity"]
    meta = {p.key: p.value for p in model.metadata_props}
    assert meta["aerloc.kind"] == "terrain" and meta["aerloc.classes"] == ",".join(CLASSES)
    assert (meta["aerloc.input_px"], meta["aerloc.patch_px"], meta["aerloc.output_stride_px"]) == \
        ("32", "28", "4")
    assert float(meta["aerloc.footprint_m"]) == pytest.approx(32 * 0.9)
    assert meta["aerloc.decoding_sha256"] == card["decoding_sha256"]
    assert card["parity_max_abs_diff"] <= 1e-4 and card["output_px"] == 8
    assert (tmp_path / "models" / "terrain.yaml").is_file()
    crops = torch.rand(3, 3, 32, 32) * 255
    out = onnx_probabilities(path)(crops.numpy())
    assert out.shape == (3, 5, 8, 8)
    np.testing.assert_allclose(out.sum(1), 1, atol=1e-5)
    _, net, _ = load_run(run, TASK.name)
    with torch.no_grad():
        np.testing.assert_allclose(out, TerrainProbabilities(net)(crops).numpy(), atol=1e-4)
    with pytest.raises(ExportError, match="does not exist"):
        load_run(tmp_path / "missing", TASK.name)
    save_config({"seed": 0}, tmp_path / "embedding_run")
    (tmp_path / "embedding_run" / "checkpoint.pt").write_bytes(b"")
    with pytest.raises(ExportError, match="not a terrain run"):
        load_run(tmp_path / "embedding_run", TASK.name)


def test_packed_canvases_classify_each_patch_as_the_patch_classifier():
    torch.manual_seed(1)
    net = TerrainNet(load_task_config(CONFIG_DIR / "terrain_skeleton.yaml",
                                      ["model.input_px=128"])).eval()
    patches = torch.rand(20, 3, 28, 28) * 255
    canvases, cells = patch_canvases(patches, 128)
    assert canvases.shape == (2, 3, 128, 128) and cells == [3, 10, 17, 24]
    with torch.no_grad():
        dense = TerrainProbabilities(net)(canvases).numpy()
        single = torch.softmax(net(patches, dense=False)[:, :, 0, 0], 1).numpy()
    picked = dense[:, :, cells][:, :, :, cells].transpose(0, 2, 3, 1).reshape(-1, 5)[:20]
    np.testing.assert_allclose(picked, single, atol=1e-5)
    assert np.array_equal(canvas_predictions(dense, cells, 20), single.argmax(1))
    with pytest.raises(ValueError, match="does not hold 4×4 patches"):
        patch_canvases(patches, 64)


def test_evaluate_terrain_subcommand(skeleton, tmp_path, capsys):
    config = load_task_config(CONFIG_DIR / "terrain_skeleton.yaml",
                              [f"data.root={skeleton['data']['root']}",
                               f"data.cache_dir={skeleton['data']['cache_dir']}",
                               "model.input_px=128", "train.steps=2"])
    # 64 px synthetic tiles are smaller than a 128 px crop: use larger ones.
    root = tmp_path / "big"
    write_terrain_tiles(root / "train", 2, seed=3, half_px=128)
    write_terrain_tiles(root / "val", 2, seed=4, half_px=128)
    config["data"]["root"] = str(root)
    train(config, tmp_path / "run")
    export_run(tmp_path / "run", tmp_path / "models", parity_crops=2)
    out = tmp_path / "terrain_val.json"
    evaluate.main(["terrain", "--models", str(tmp_path / "models"), "--per-tile", "10",
                   "--crops", "3", "--out", str(out)])
    result = json.loads(out.read_text())
    assert "patches: accuracy" in capsys.readouterr().out
    patches, dense = result["patches"], result["dense"]
    assert patches["count"] == 20 and sum(map(sum, patches["confusion"])) == 20
    assert sum(map(sum, dense["confusion"])) == 3 * 32 * 32 == 3 * dense["cells_per_crop"]
    assert sum(map(sum, dense["interior"]["confusion"])) == 3 * 26 * 26
    assert 0 <= patches["accuracy"] <= 1 and result["paper_sat6_accuracy"] == 0.9571
    assert sum(result["label_frequencies"].values()) == pytest.approx(1)
    with pytest.raises(SystemExit, match="terrain.yaml is missing"):
        evaluate.main(["terrain", "--models", str(tmp_path / "nowhere")])
