import math

import numpy as np
import pytest
import torch

from train.core.geometry import GeoTransform, render_node_views, render_views, view_affines, view_window, wrap_angle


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


def test_views_of_each_node_from_its_window_are_the_views_from_the_whole_raster():
    # A uint8 raster (3 channels); nodes anywhere, two of them hanging off the edges, 8 yaws each.
    rows, cols = torch.meshgrid(torch.arange(100), torch.arange(120), indexing="ij")
    raster = torch.stack([(rows * 2 + cols) % 256, (rows * cols) % 251, (3 * rows) % 256]).to(torch.uint8)
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.uniform(1060, 1180, 4), [TRANSFORM.x0 + 2.0, TRANSFORM.x0 + 238.0]])
    y = np.concatenate([rng.uniform(4860, 4940, 4), [TRANSFORM.y0 - 3.0, TRANSFORM.y0 - 198.0]])
    yaws = np.arange(8) * math.pi / 4 + 0.1
    views = render_node_views(raster, TRANSFORM, x, y, yaws, 30.0, 12)
    whole = render_views(raster.float(), TRANSFORM, np.repeat(x, 8), np.repeat(y, 8), np.tile(yaws, len(x)), 30.0, 12)
    # Float32 sampling coordinates: a hundredth of a grey level at most.
    torch.testing.assert_close(views, whole, rtol=0, atol=1e-2)
    # A node's views are the same whichever nodes share its batch.
    torch.testing.assert_close(render_node_views(raster, TRANSFORM, x[2:3], y[2:3], yaws, 30.0, 12), views[16:24],
                               rtol=0, atol=0)


def test_a_window_holds_only_what_its_views_reach():
    raster = torch.ones(1, 1000, 1000, dtype=torch.uint8)
    x, y = TRANSFORM.pixel_to_world(400.3, 500.6)
    window, window_transform = view_window(raster, TRANSFORM, x, y, 20.0)
    # 20 m / √2 = 14.1 m = 7.07 px each side, plus the 2 px margin: 9.07 px, a side of 20 px.
    assert window.dtype == torch.float32 and window.shape == (1, 20, 20)
    assert window_transform.pixel_to_world(0, 0) == TRANSFORM.pixel_to_world(391, 491)
    assert (window == 1).all()
    # Off the raster's corner the window keeps its side, zeros where the raster ends.
    corner, _ = view_window(raster, TRANSFORM, *TRANSFORM.pixel_to_world(1.0, 1.0), 20.0)
    assert corner.shape == (1, 20, 20) and corner[0, :9, :9].sum() == 0 and corner[0, 9:, 9:].min() == 1
