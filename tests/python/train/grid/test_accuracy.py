import math

import numpy as np
import pytest

from train.grid.accuracy import CachedDescriptors, interpolated, neighbour_views, storage_per_area


def test_storage_per_50_km2():
    assert storage_per_area(80, 16, 16, "int8") == pytest.approx(2.0e6)
    # The paper's 5.8 MB: float32, Θ = 8, D = 16 at about 66 m.
    assert storage_per_area(66.4, 8, 16, "float32") == pytest.approx(5.8e6, rel=0.01)


def test_neighbours_surround_the_pose():
    origin = (1000.0, 5000.0)
    (i0, j0), nodes, poses = neighbour_views(1125.0, 4890.0, math.radians(100), origin, 50.0, 8)
    assert (i0, j0) == (2, 2)
    xs, ys, yaws = zip(*poses)
    assert (min(xs), max(xs), min(ys), max(ys)) == (1100.0, 1150.0, 4850.0, 4900.0)
    assert sorted(set(k for _, _, k in nodes)) == [2, 3]  # 90° and 135° bracket 100°
    assert len(set(poses)) == 8


def test_interpolation_reproduces_a_field_linear_in_position_and_yaw():
    # Fill the cache with a descriptor field linear in x, y and (within a bin pair) in yaw.
    descriptors = CachedDescriptors(model=None, raster=None, transform=None)
    origin, spacing, orientations = (0.0, 0.0), 40.0, 16
    field = lambda x, y, yaw: np.array([0.1 * x, -0.2 * y, 3.0 * yaw], np.float32)
    x, y, yaw = 57.0, -23.0, math.radians(50)
    for pose in neighbour_views(x, y, yaw, origin, spacing, orientations)[2]:
        descriptors.cache[descriptors.key(pose)] = field(*pose)
    value = interpolated(descriptors, x, y, yaw, origin, spacing, orientations, 3)
    np.testing.assert_allclose(value, field(x, y, yaw), rtol=1e-5)
