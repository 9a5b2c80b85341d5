"""train.terrain: labels, the patch ↔ fully convolutional equivalence, augmentation, the task
under the shared trainer (resume, log, learning), metrics and the ONNX export."""
import csv

import numpy as np
import onnx
import pytest
import torch
from PIL import Image

from train.core.config import CONFIG_DIR, save_config
from train.terrain.classes import BUILDING, CLASSES, OTHER, ROAD, VEGETATION, WATER
from train.terrain.export import canvas_predictions, export_run, onnx_probabilities, patch_canvases
from train.terrain.network import TerrainNet, TerrainProbabilities
from train.terrain.patches import (DENSE_PAD_PX, PATCH_PX, augment, block_majority, crop_labels,
                                   decoded_tiles, dihedral, even_patches, grid_side)
from train.terrain.task import TASK, accuracy_summary, confusion_matrix
from train.training.distributed import parameter_checksum
from train.training.onnx_io import ExportError, load_run
from train.training.task import load_task_config
from train.training.trainer import train

MAP_COLOUR = {OTHER: (232, 228, 220), BUILDING: (244, 241, 236), ROAD: (252, 252, 252),
              VEGETATION: (200, 220, 172), WATER: (176, 208, 252)}
AERIAL_COLOUR = {OTHER: (130, 115, 100), BUILDING: (210, 210, 215), ROAD: (70, 70, 75),
                 VEGETATION: (40, 95, 40), WATER: (30, 45, 95)}
HALF_PX, BLOCK_PX = 64, 16


def write_terrain_tiles(directory, count, seed, half_px=HALF_PX):
    """pix2pix-style tiles whose map half is blocks of the real map colours and whose aerial
    half is the same blocks in a class colour with noise: a learnable terrain task."""
    rng = np.random.default_rng(seed)
    directory.mkdir(parents=True)
    for index in range(1, count + 1):
        blocks = rng.integers(0, len(CLASSES), (half_px // BLOCK_PX,) * 2)
        classes = np.kron(blocks, np.ones((BLOCK_PX, BLOCK_PX), int))
        cartographic = np.array([MAP_COLOUR[c] for c in range(5)], np.uint8)[classes]
        aerial = np.array([AERIAL_COLOUR[c] for c in range(5)], float)[classes]
        aerial = np.clip(aerial + rng.normal(0, 12, aerial.shape), 0, 255).astype(np.uint8)
        Image.fromarray(np.concatenate([aerial, cartographic], 1)).save(
            directory / f"{index}.jpg", quality=95)


@pytest.fixture(scope="module")
def terrain_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("terrain_data")
    write_terrain_tiles(root / "train", 6, seed=0)
    write_terrain_tiles(root / "val", 3, seed=1)
    return root


@pytest.fixture
def skeleton(terrain_root, tmp_path):
    return load_task_config(CONFIG_DIR / "terrain_skeleton.yaml",
                            [f"data.root={terrain_root}", f"data.cache_dir={tmp_path / 'cache'}"])


def test_block_majority_and_patch_labels():
    classes = np.zeros((8, 8), np.uint8)
    classes[:4, 4:] = WATER
    classes[4:, :4] = ROAD
    classes[4, 4:7] = BUILDING    # 3 of 16 in the lower right block: OTHER keeps it
    assert block_majority(classes, 4).tolist() == [[OTHER, WATER], [ROAD, OTHER]]
    tie = np.array([[VEGETATION, VEGETATION], [BUILDING, BUILDING]], np.uint8)
    assert block_majority(tie, 2).tolist() == [[BUILDING]]   # ties: the lower index

    # The label of a 28×28 patch is its central 4×4 block [12, 16)²; a 36 px crop holds a 3×3
    # grid of patches at 4 px spacing.
    crop = np.full((1, 36, 36), OTHER, np.uint8)
    crop[0, 12:16, 12:16] = WATER
    crop[0, 20:24, 16:20] = ROAD
    assert grid_side(36) == 3 and DENSE_PAD_PX == 12
    assert crop_labels(crop).tolist() == [[[WATER, OTHER, OTHER], [OTHER, OTHER, OTHER],
                                           [OTHER, ROAD, OTHER]]]
    assert crop_labels(crop[:, :28, :28]).tolist() == [[[WATER]]]
    with pytest.raises(ValueError, match="crop_px must be 28"):
        grid_side(30)


def test_dense_output_is_the_patch_classifier_at_every_cell():
    torch.manual_seed(0)
    config = load_task_config(CONFIG_DIR / "terrain_skeleton.yaml")
    net = TerrainNet(config)
    for module in net.modules():             # non-trivial batch-norm statistics
        if isinstance(module, torch.nn.BatchNorm2d):
            module.running_mean.uniform_(-0.5, 0.5)
            module.running_var.uniform_(0.5, 2.0)
    net.eval()
    image = torch.rand(1, 3, 32, 32) * 255
    with torch.no_grad():
        dense = net(image)                    # (1, C, 8, 8)
        assert dense.shape == (1, len(CLASSES), 8, 8)
        # Outside the crop the dense mode sees the mean colour: pad with it to cut the patches.
        mean = net.mean.view(3, 1, 1)
        padded = mean.expand(3, 32 + 2 * DENSE_PAD_PX, 32 + 2 * DENSE_PAD_PX).clone()
        padded[:, DENSE_PAD_PX:-DENSE_PAD_PX, DENSE_PAD_PX:-DENSE_PAD_PX] = image[0]
        for a, b in [(0, 0), (3, 5), (7, 7), (2, 6)]:
            # Cell (a, b) is centred on input pixel ((b + 0.5)·4, (a + 0.5)·4): the patch
            # spans columns 4b − 12 … 4b + 15, i.e. padded columns 4b … 4b + 27.
            patch = padded[:, 4 * a:4 * a + PATCH_PX, 4 * b:4 * b + PATCH_PX].unsqueeze(0)
            single = net(patch, dense=False)[0, :, 0, 0]
            assert torch.allclose(single, dense[0, :, a, b], atol=1e-4)
        probabilities = TerrainProbabilities(net)(image)
        assert torch.allclose(probabilities.sum(1), torch.ones(1, 8, 8))


def test_augmentation_turns_the_label_grid_with_the_crop():
    rng = np.random.default_rng(0)
    classes = torch.from_numpy(rng.integers(0, 5, (16, 36, 36)).astype(np.uint8))
    labels = torch.from_numpy(crop_labels(classes.numpy()).astype(np.int64))
    turns, flip = torch.arange(16) % 4, torch.arange(16) >= 8
    # Labels of the turned class crops = the turned label grids: the patch grid is symmetric.
    turned = crop_labels(dihedral(classes, turns, flip).numpy())
    assert np.array_equal(turned, dihedral(labels, turns, flip).numpy())

    data = {"brightness": 0.0, "contrast": 0.0, "channel_gain": 0.0, "noise": 0.0}
    crops = classes.float().unsqueeze(1).expand(16, 3, 36, 36).contiguous()
    out, out_labels = augment(crops, labels, data, torch.Generator().manual_seed(3))
    assert np.array_equal(crop_labels(out[:, 0].round().to(torch.uint8).numpy()), out_labels.numpy())
    assert not torch.equal(out, crops)
    jitter = {"brightness": 0.2, "contrast": 0.2, "channel_gain": 0.08, "noise": 3.0}
    bright, _ = augment(torch.full((64, 3, 28, 28), 128.0), torch.zeros(64, 1, 1, dtype=torch.long),
                        jitter, torch.Generator().manual_seed(0))
    means = bright.mean(dim=(1, 2, 3))
    assert 0 <= bright.min() and bright.max() <= 255
    assert means.min() < 120 and means.max() > 136 and (means - 128).abs().max() < 0.35 * 128


def test_decoded_tiles_are_cached_with_their_labels(terrain_root, skeleton):
    tiles = decoded_tiles(skeleton, "train")
    assert tiles.shape == (6, 4, HALF_PX, HALF_PX) and tiles.dtype == np.uint8
    assert np.array_equal(decoded_tiles(skeleton, "train", 2), tiles[:2])
    # The map half decodes to the blocks it was drawn from (JPEG at quality 95).
    aerial = tiles[0, :3].astype(int)
    for cls, colour in AERIAL_COLOUR.items():
        inside = (tiles[0, 3] == cls)
        if inside.any():
            assert np.abs(aerial[:, inside].mean(1) - colour).max() < 12
    patches, labels = even_patches(tiles, 5, seed=0)
    assert patches.shape == (30, 3, 28, 28) and labels.shape == (30,)
    again, _ = even_patches(tiles, 5, seed=0)
    assert torch.equal(patches, again)


def test_accuracy_summary_from_a_known_confusion():
    labels = np.array([0, 0, 0, 1, 1, 2, 2, 2, 2, 3])
    predictions = np.array([0, 0, 1, 1, 1, 2, 2, 0, 2, 3])
    confusion = confusion_matrix(labels, predictions)
    assert confusion[0].tolist() == [2, 1, 0, 0, 0] and confusion[2].tolist() == [1, 0, 3, 0, 0]
    summary = accuracy_summary(confusion)
    assert summary["accuracy"] == pytest.approx(0.8)
    assert summary["per_class"]["other"]["accuracy"] == pytest.approx(2 / 3)
    assert summary["per_class"]["building"]["precision"] == pytest.approx(2 / 3)
    assert summary["per_class"]["water"]["accuracy"] is None      # absent from the truth
    assert summary["mean_class_accuracy"] == pytest.approx((2 / 3 + 1 + 0.75 + 1) / 4)


def log_rows(run):
    with open(run / "log.csv") as f:
        return list(csv.DictReader(f))


def saved_checksum(run, config):
    net = TerrainNet(config)
    net.load_state_dict(torch.load(run / "checkpoint.pt", weights_only=False)["model"])
    return parameter_checksum(net)


def test_terrain_task_trains_resumes_and_logs_under_the_shared_trainer(skeleton, tmp_path):
    whole, split = tmp_path / "whole", tmp_path / "split"
    last = train(skeleton, whole)
    assert int(last["step"]) == 4 and last["val_accuracy"] != ""
    assert {p.name for p in whole.iterdir()} == {"config.yaml", "checkpoint.pt", "log.csv",
                                                 "curves.png"}
    assert list(log_rows(whole)[0]) == ["step", "loss", "lr", "samples_per_s", "elapsed_s",
                                        "val_accuracy", "val_mean_class_accuracy"]
    assert load_task_config(whole / "config.yaml") == skeleton
    train(skeleton, split, until_step=2)
    train(skeleton, split)
    assert saved_checksum(split, skeleton) == saved_checksum(whole, skeleton)
    assert [r["loss"] for r in log_rows(split)] == [r["loss"] for r in log_rows(whole)]


def test_terrain_task_learns_the_synthetic_classes(skeleton, tmp_path):
    config = load_task_config(CONFIG_DIR / "terrain_skeleton.yaml",
                              [f"data.root={skeleton['data']['root']}",
                               f"data.cache_dir={skeleton['data']['cache_dir']}",
                               "train.steps=100", "train.val_every=100", "data.batch=8",
                               "train.lr=0.003", "model.widths=[16, 16, 32]",
                               "train.val_per_tile=40"])
    last = train(config, tmp_path / "run")
    assert float(last["val_accuracy"]) > 0.7    # chance: about 0.2


def test_unknown_task_and_bad_keys_are_one_line_errors(tmp_path):
    from train.training import trainer as train_module

    (tmp_path / "bad.yaml").write_text("task: segmentation\n")
    with pytest.raises(SystemExit, match="unknown task 'segmentation'"):
        train_module.main(["--config", str(tmp_path / "bad.yaml"), "--out", str(tmp_path / "r")])
    (tmp_path / "typo.yaml").write_text("task: terrain\ndata: {crop: 60}\n")
    with pytest.raises(SystemExit, match="unknown config key 'crop'"):
        train_module.main(["--config", str(tmp_path / "typo.yaml"), "--out", str(tmp_path / "r")])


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
    import json

    from train.evaluation import evaluate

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
