import math

import numpy as np
import pytest
import torch

from train.core.geometry import GeoTransform, render_views, view_affines, wrap_angle


@pytest.fixture
def ramp():
    """A raster whose every pixel value is unique, so any misplaced sample shows."""
    return torch.arange(100 * 120, dtype=torch.float32).reshape(1, 100, 120)


TRANSFORM = GeoTransform(x0=1000.0, y0=5000.0, gsd=2.0)


def test_north_facing_view_is_the_north_up_crop(ramp):
    x, y = TRANSFORM.pixel_to_world(60, 50)  # a pixel corner: 10-pixel crops align exactly
    view = render_views(ramp, TRANSFORM, x, y, math.pi / 2, 20.0, 10)
    assert torch.allclose(view[0, 0], ramp[0, 45:55, 55:65])


@pytest.mark.parametrize("quarter_turns", [0, 1, 2, 3])
def test_yaw_rotates_the_view_counter_clockwise(ramp, quarter_turns):
    # yaw = pi/2 is north-up; each further +pi/2 (turning left) rotates the ground clockwise in the image
    x, y = TRANSFORM.pixel_to_world(60, 50)
    yaw = math.pi / 2 + quarter_turns * math.pi / 2
    view = render_views(ramp, TRANSFORM, x, y, yaw, 20.0, 10)
    assert torch.allclose(view[0, 0], torch.rot90(ramp[0, 45:55, 55:65], -quarter_turns))


def test_image_up_is_the_flight_direction(ramp):
    # Flying east (yaw 0): the top row of the image is the eastmost column of the crop, and the
    # image's right is the aircraft's right (south), so the row runs north to south.
    x, y = TRANSFORM.pixel_to_world(60, 50)
    view = render_views(ramp, TRANSFORM, x, y, 0.0, 20.0, 10)
    assert torch.allclose(view[0, 0, 0, :], ramp[0, 45:55, 64])


def test_footprint_scales_the_view(ramp):
    x, y = TRANSFORM.pixel_to_world(60, 50)
    wide = render_views(ramp, TRANSFORM, x, y, math.pi / 2, 40.0, 10)
    # 40 m over 10 px at 2 m per raster pixel: every output pixel spans two raster pixels
    assert torch.allclose(wide[0, 0, 0, 0], ramp[0, 40:42, 50:52].mean())


def test_outside_the_raster_is_zero(ramp):
    view = render_views(ramp, TRANSFORM, TRANSFORM.x0 - 500, TRANSFORM.y0, 0.0, 20.0, 8)
    assert torch.count_nonzero(view) == 0


def test_batch_broadcasts_scalars():
    assert view_affines((10, 10), TRANSFORM, np.zeros(5), 0.0, 0.0, 10.0).shape == (5, 2, 3)


def test_world_pixel_round_trip():
    col, row = TRANSFORM.world_to_pixel(*TRANSFORM.pixel_to_world(12.5, 7.25))
    assert (col, row) == pytest.approx((12.5, 7.25))


@pytest.mark.parametrize("angle, wrapped", [(math.pi, math.pi), (-math.pi, math.pi), (3 * math.pi / 2, -math.pi / 2),
                                            (0.1, 0.1), (-7.0, -7.0 + 2 * math.pi)])
def test_wrap_angle(angle, wrapped):
    assert wrap_angle(angle) == pytest.approx(wrapped)
