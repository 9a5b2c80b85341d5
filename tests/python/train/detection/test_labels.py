"""train.detection.labels: building components from the map, their rendering into crops and
the objects a crop counts."""
import math

import numpy as np
import pytest
import torch
from PIL import Image

from tests.python.train.detection.conftest import TILE_PX
from train.core.geometry import GeoTransform, render_views
from train.detection.labels import InstanceTable, building_labels, crop_objects, render_labels, world_to_view
from train.embedding.data import Poses
from train.terrain import classes as map_classes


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
