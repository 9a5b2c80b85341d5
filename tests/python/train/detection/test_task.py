import json
import math

import numpy as np
import onnx
import pytest
import torch
from PIL import Image

from tests.python.train.conftest import REPO_ROOT
from train.core.config import CONFIG_NAME
from train.core.geometry import GeoTransform, render_views
from train.detection.data import BuildingStore, DetectionBatchSampler
from train.detection.export import ONNX_NAME, onnx_predict
from train.detection.labels import InstanceTable, building_labels, crop_objects, render_labels, world_to_view
from train.detection.metrics import detection_metrics, match
from train.detection.network import STRIDE, decode, detection_loss, encode_targets, heatmap_peaks
from train.detection.statistics import peaks_on_components
from train.embedding.data import Poses
from train.embedding.export import main as export_main
from train.evaluation.evaluate import main as evaluate_main
from train.terrain import classes as map_classes
from train.training.onnx_io import read_metadata
from train.training.task import load_task_config
from train.training.trainer import train

SKELETON = REPO_ROOT / "python" / "train" / "configs" / "detector_skeleton.yaml"
BACKGROUND, BUILDING, ROAD = (232, 228, 220), (244, 241, 236), (252, 252, 252)
TILE_PX = 120


def write_building_tiles(directory, count, seed):
    """Map halves in the map's real colours (background, buildings, a street) and aerial halves
    with dark ground and bright roofs at the same places, as JPEGs like the data set."""
    rng = np.random.default_rng(seed)
    directory.mkdir(parents=True)
    for index in range(1, count + 1):
        cartographic = np.empty((TILE_PX, TILE_PX, 3), np.uint8)
        cartographic[:] = BACKGROUND
        aerial = np.full((TILE_PX, TILE_PX, 3), 60, np.uint8)
        cartographic[:, 57:63] = ROAD
        aerial[:, 57:63] = 120
        for _ in range(14):
            w, h = rng.integers(6, 14, 2)
            x, y = rng.integers(2, TILE_PX - 16, 2)
            cartographic[y:y + h, x:x + w] = BUILDING
            aerial[y:y + h, x:x + w] = 220
        Image.fromarray(np.concatenate([aerial, cartographic], 1)).save(directory / f"{index}.jpg",
                                                                         quality=95)


@pytest.fixture(scope="module")
def building_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("buildings")
    write_building_tiles(root / "train", 4, seed=0)
    write_building_tiles(root / "val", 2, seed=1)
    return root


@pytest.fixture
def skeleton_config(building_root, tmp_path):
    return load_task_config(SKELETON, [f"data.root={building_root}",
                                       f"data.cache_dir={tmp_path / 'cache'}", "data.tile_gsd_m=1.0"])


def test_building_labels_are_the_components_of_building_instances(building_root):
    tile = np.asarray(Image.open(building_root / "train" / "1.jpg"))[:, TILE_PX:]
    labels = building_labels(tile)
    table = InstanceTable.of(labels)
    instances = map_classes.building_instances(map_classes.decode_map(tile), min_area_px=1)
    assert len(instances) == labels.max() >= 5
    for instance in instances:
        x0, y0, x1, y1 = instance.box
        candidates = np.unique(labels[y0:y1, x0:x1])
        label = next(k for k in candidates if k and table.area_px[k] == instance.area_px
                     and np.allclose(table.centroid[k], instance.centroid))
        rows, cols = np.nonzero(labels == label)
        assert (cols.min(), rows.min(), cols.max() + 1, rows.max() + 1) == instance.box


def test_world_to_view_inverts_the_rendering():
    """The centroid of a blob rendered by render_views lands where world_to_view puts it."""
    transform = GeoTransform(x0=0.0, y0=200.0, gsd=1.0)
    raster = torch.zeros(1, 200, 200)
    raster[0, 80:90, 110:126] = 1.0  # a 16 × 10 m block; centre (118, 200 − 85) m
    for yaw in (0.0, 0.7, 2.0, 4.5):
        view = render_views(raster, transform, 112.0, 120.0, yaw, 60.0, 60)[0, 0].numpy()
        rows, cols = np.nonzero(view > 0.5)
        u, v = world_to_view(118.0, 115.0, 112.0, 120.0, yaw, 60.0, 60)
        assert cols.mean() + 0.5 == pytest.approx(float(u), abs=0.6)
        assert rows.mean() + 0.5 == pytest.approx(float(v), abs=0.6)


def test_render_labels_is_nearest_neighbour_with_the_views_geometry():
    transform = GeoTransform(x0=0.0, y0=100.0, gsd=1.0)
    labels = np.zeros((100, 100), np.uint16)
    labels[40:50, 30:60] = 7
    labels[70:75, 70:75] = 300
    poses = Poses(np.zeros(2, int), np.array([50.0, 50.0]), np.array([50.0, 50.0]),
                  np.array([0.0, math.pi / 2]), np.array([100.0, 100.0]))
    crops = render_labels(labels, transform, poses, 100)
    assert set(np.unique(crops)) == {0, 7, 300}
    # Yaw is ENU (docs/conventions.md): at yaw 0 the view's up is east, at π/2 north, so the
    # 30 m (east–west) × 10 m block is 10 px wide and 30 high, then 30 wide and 10 high.
    for crop, size in zip(crops, [(10, 30), (30, 10)]):
        rows, cols = np.nonzero(crop == 7)
        assert (np.ptp(cols) + 1, np.ptp(rows) + 1) == size and len(rows) == 300


def test_crop_objects_counts_by_centroid_and_ignores_cut_and_merged_instances():
    crop = np.zeros((40, 40), np.int64)
    crop[5:15, 5:15] = 1     # inside: an object
    crop[30:40, 10:20] = 2   # cut by the bottom edge, centroid outside: ignored
    crop[20:28, 30:40] = 3   # cut, centroid inside: an object (visible box)
    crop[0:3, 20:23] = 4     # a 9-pixel speck: background
    crop[18:20, 0:2] = 5     # part of a huge component: ignored
    area = np.array([0, 100, 200, 100, 9, 10_000])
    centroid = np.array([[0, 0], [10, 10], [15, 45], [37, 24], [21.5, 1.5], [5, 19]], float)
    table = InstanceTable(area, centroid)
    objects, ignored = crop_objects(crop, table, centroid, 16, 5000)
    np.testing.assert_array_equal(objects, [[5, 5, 15, 15], [30, 20, 40, 28]])
    np.testing.assert_array_equal(ignored, [[10, 30, 20, 40], [0, 18, 2, 20]])


def perfect_outputs(targets):
    """The exported outputs a perfect detector would give for ``targets``."""
    box = targets["box"].clone()
    box[:, :2] *= STRIDE
    box[:, 2:] = box[:, 2:].exp() * STRIDE
    return targets["heatmap"], box


def test_targets_decode_back_to_the_boxes():
    boxes = [np.array([[4.0, 8.0, 20.0, 16.0], [40.0, 40.0, 63.0, 60.0]]), np.zeros((0, 4))]
    targets = encode_targets(boxes, [np.zeros((0, 4))] * 2, 64, 0.15, 0.5)
    assert targets["heatmap"].shape == (2, 1, 16, 16)
    assert int((targets["heatmap"] == 1).sum()) == 2 and int(targets["box_mask"].sum()) == 2
    assert float(targets["heatmap"][1].max()) == 0.0
    found = decode(*perfect_outputs(targets), threshold=0.5)
    np.testing.assert_allclose(found[0][:, 1:], boxes[0], atol=1e-4)  # equal scores: row-major
    assert found[1].shape == (0, 5)
    rows = detection_metrics(found, boxes, [np.zeros((0, 4))] * 2, [0.5])
    assert (rows[0]["precision"], rows[0]["recall"], rows[0]["count_mae"]) == (1.0, 1.0, 0.0)


def test_match_counts_false_positives_duplicates_and_ignored():
    truth = np.array([[0.0, 0, 10, 10], [20, 20, 30, 30]])
    ignore = np.array([[40.0, 40, 50, 50]])
    detections = np.array([[0.9, 0, 0, 10, 10],      # right
                           [0.8, 1, 1, 10, 10],      # duplicate of the first: false positive
                           [0.7, 40, 41, 50, 50],    # an ignored object: neither
                           [0.6, 60, 60, 70, 70]])   # nothing there: false positive
    assert match(detections, truth, ignore) == (1, 2, 1)
    rows = detection_metrics([detections], [truth], [ignore], [0.5, 0.85])
    assert rows[0]["precision"] == pytest.approx(1 / 3) and rows[0]["recall"] == 0.5
    assert rows[0]["count_bias"] == 2.0  # the C++ side counts all 4 peaks against 2 objects
    assert rows[1]["precision"] == 1.0 and rows[1]["count_mae"] == 1.0


def test_heatmap_peaks_are_3x3_maxima_above_the_threshold():
    heatmap = torch.zeros(1, 1, 6, 6)
    heatmap[0, 0, 1, 1], heatmap[0, 0, 1, 2] = 0.9, 0.5   # neighbour of a higher cell: no peak
    heatmap[0, 0, 4, 4] = 0.4
    heatmap[0, 0, 4, 1] = 0.2                             # below the threshold
    peaks = heatmap_peaks(heatmap, 0.3)
    assert torch.nonzero(peaks[0, 0]).tolist() == [[1, 1], [4, 4]]


def test_loss_prefers_the_targets_and_skips_ignored_cells():
    boxes = [np.array([[8.0, 8.0, 24.0, 20.0]])]
    ignore = [np.array([[40.0, 40.0, 64.0, 64.0]])]
    targets = encode_targets(boxes, ignore, 64, 0.15, 0.5)
    heatmap, _ = perfect_outputs(targets)
    good_logits = torch.logit(heatmap.clamp(1e-4, 1 - 1e-4))
    box = targets["box"].clone()
    good = detection_loss(good_logits, box, targets, 1.0)
    bad = detection_loss(torch.zeros_like(good_logits), box + 1, targets, 1.0)
    assert float(good["loss"]) < 0.05 < float(bad["loss"])
    assert float(good["box_l1"]) == 0.0 and float(bad["box_l1"]) == pytest.approx(4.0)
    # A confident false detection inside the ignored box costs nothing, outside it does.
    inside, outside = good_logits.clone(), good_logits.clone()
    inside[0, 0, 13, 13] = 5.0
    outside[0, 0, 2, 13] = 5.0
    assert float(detection_loss(inside, box, targets, 1.0)["loss"]) == pytest.approx(
        float(good["loss"]), abs=1e-6)
    assert float(detection_loss(outside, box, targets, 1.0)["loss"]) > float(good["loss"]) + 1


def test_sampler_batches_are_seeded_and_resumable(skeleton_config):
    store = BuildingStore(skeleton_config, "train")
    first = DetectionBatchSampler(store, skeleton_config, seed=3)
    first.sample()
    state = first.state_dict()
    expected = first.sample()
    second = DetectionBatchSampler(store, skeleton_config, seed=99)
    second.load_state_dict(state)
    again = second.sample()
    torch.testing.assert_close(again["images"], expected["images"])
    torch.testing.assert_close(again["targets"]["heatmap"], expected["targets"]["heatmap"])
    assert expected["images"].shape == (4, 3, 32, 32)
    assert sum(len(o) for o in expected["objects"]) > 0
    # the tune tile (the last) is never sampled
    assert (first.poses().tile < len(store) - 1).all()


def test_train_export_evaluate(skeleton_config, tmp_path, capsys):
    run = tmp_path / "run"
    last = train(skeleton_config, run, until_step=2)
    assert last["step"] == 2
    last = train(skeleton_config, run)  # resumes
    assert last["step"] == 4 and last["tune_f1"] != ""
    models = tmp_path / "models"
    export_main(["--run", str(run), "--out", str(models), "--parity-crops", "4"])
    path = models / ONNX_NAME
    graph = onnx.load(str(path)).graph
    assert [o.name for o in graph.output] == ["heatmap", "box"]
    assert "Identity" not in {node.op_type for node in graph.node}
    meta = read_metadata(path)
    assert meta["aerloc.kind"] == "detector" and meta["aerloc.object_classes"] == "building"
    assert (meta["aerloc.input_px"], meta["aerloc.output_stride_px"]) == ("32", "4")
    assert float(meta["aerloc.metres_per_pixel"]) == pytest.approx(1.0)
    assert meta["aerloc.decoding_sha256"] == map_classes.decoding_sha256()
    heatmap, box = onnx_predict(path)(np.full((3, 3, 32, 32), 128, np.float32))
    assert heatmap.shape == (3, 1, 8, 8) and box.shape == (3, 4, 8, 8)
    assert ((heatmap >= 0) & (heatmap <= 1)).all()
    evaluate_main(["detector", "--models", str(models), "--crops", "10"])
    result = json.loads((models / "detector_val.json").read_text())
    assert result["summary"]["threshold"] == float(meta["aerloc.detection_threshold"])
    assert result["crops"] == 10 and 0 <= result["summary"]["recall"] <= 1
    assert "precision" in capsys.readouterr().out


def test_detector_learns_bright_roofs(skeleton_config, tmp_path):
    """A short run on the synthetic tiles finds most roofs: the loss, targets and decoding fit
    together (an untrained detector finds none)."""
    config = load_task_config(SKELETON, [f"data.root={skeleton_config['data']['root']}",
                                         f"data.cache_dir={skeleton_config['data']['cache_dir']}",
                                         "data.tile_gsd_m=1.0", "data.batch=8", "train.steps=150",
                                         "train.lr=0.01", "train.val_every=150",
                                         "train.checkpoint_every=150", "train.log_every=50",
                                         "train.val_crops=40"])
    last = train(config, tmp_path / "run")
    assert float(last["tune_recall"]) > 0.5 and float(last["tune_precision"]) > 0.5


def test_bad_inputs_fail_with_one_line_errors(tmp_path, skeleton_config):
    with pytest.raises(SystemExit, match="detector.yaml is missing"):
        evaluate_main(["detector", "--models", str(tmp_path)])
    with pytest.raises(SystemExit, match="--crops must be"):
        evaluate_main(["detector", "--models", str(tmp_path), "--crops", "0"])
    run = tmp_path / "run"
    run.mkdir()
    (run / CONFIG_NAME).write_text("task: detector\n")
    with pytest.raises(SystemExit, match="checkpoint.pt is missing"):
        export_main(["--run", str(run), "--out", str(tmp_path / "models")])
    with pytest.raises(ValueError, match="leaves no training tile"):
        DetectionBatchSampler(BuildingStore(skeleton_config, "val"),
                                       {**skeleton_config, "detector": {
                                           **skeleton_config["detector"], "tune_tiles": 2}}, 0)


def test_peaks_on_components_attributes_each_peak_to_the_ground_under_it(skeleton_config):
    store = BuildingStore(skeleton_config, "val")
    cells = skeleton_config["data"]["input_px"] // STRIDE

    def one_peak_at_the_centre(images):
        heatmap = np.zeros((len(images), 1, cells, cells), np.float32)
        heatmap[:, 0, cells // 2, cells // 2] = 1.0
        box = np.zeros((len(images), 4, cells, cells), np.float32)
        box[:, 2:] = 2.0
        return heatmap, box

    result = peaks_on_components(one_peak_at_the_centre, store, skeleton_config, 30, 0, 0.5)
    assert sum(result["peaks"].values()) == 30
    footprint = skeleton_config["data"]["footprint_m"]
    assert sum(result["area_m2"].values()) == pytest.approx(30 * footprint ** 2)
    # The synthetic tiles have no component above 2000 m², but buildings and open ground.
    assert result["peaks"]["merged"] == 0 and result["area_m2"]["merged"] == 0
    assert result["peaks"]["object"] > 0 and result["peaks"]["other"] > 0
