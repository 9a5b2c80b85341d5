import copy
import math

import torch

from train.core.config import DEFAULTS
from train.embedding import camera_residual


def config(**overrides) -> dict:
    cfg = copy.deepcopy(DEFAULTS["data"]["camera_residual"])
    cfg.update(overrides)
    return cfg


def views(n=6, size=32, seed=0) -> torch.Tensor:
    generator = torch.Generator().manual_seed(seed)
    return torch.rand(n, 3, size, size, generator=generator) * 200 + 20


def one(value: float) -> torch.Tensor:
    return torch.tensor([value], dtype=torch.float64)


def test_no_tilt_and_no_distortion_is_the_identity():
    x = views()
    same = camera_residual.augment(x, config(p=1.0, tilt_deg=0.0, edge_distortion=0.0),
                                   torch.Generator().manual_seed(1))
    torch.testing.assert_close(same, x, atol=1e-3, rtol=0)


def test_probability_zero_leaves_every_view_alone_and_the_defaults_are_seeded():
    x = views(n=16)
    torch.testing.assert_close(camera_residual.augment(x, config(p=0.0), torch.Generator().manual_seed(1)), x)
    cfg = config(p=1.0)
    a = camera_residual.augment(x, cfg, torch.Generator().manual_seed(3))
    b = camera_residual.augment(x, cfg, torch.Generator().manual_seed(3))
    c = camera_residual.augment(x, cfg, torch.Generator().manual_seed(4))
    torch.testing.assert_close(a, b)
    assert not torch.allclose(a, c)
    assert a.shape == x.shape and 0 <= a.min() and a.max() <= 255


def test_a_pitch_keystones_the_view_as_a_turned_pinhole_camera_does():
    # Turning the camera by θ about the view's x axis: a row at y = ±t (t = tan of the half field
    # of view) is scaled horizontally by 1/(cos θ ± t·sin θ), so the top and bottom rows' widths
    # differ by (cos θ − t sin θ)/(cos θ + t sin θ); the centre stays at the centre.
    size, theta, fov = 64, math.radians(8.0), math.radians(50.0)
    t = math.tan(fov / 2)
    grid = camera_residual.source_grid(size, one(0.0), one(theta), one(t), one(0.0))[0].double()
    top, bottom = grid[0], grid[-1]  # rows y ≈ −1 and +1 (the outermost pixel centres)
    y_edge = 1 - 1 / size
    width_top = top[-1, 0] - top[0, 0]
    width_bottom = bottom[-1, 0] - bottom[0, 0]
    c, s = math.cos(theta), math.sin(theta)
    expected = (c + y_edge * t * s) / (c - y_edge * t * s)
    assert abs(float(width_top / width_bottom) - expected) < 1e-6
    assert abs(expected - 1) > 0.05  # a real keystone, not a rounding effect
    # An odd size has a pixel centre at the view's centre, g = (0, 0): it samples itself.
    centre = camera_residual.source_grid(3, one(0.1), one(-0.07), one(t), one(0.02))[0, 1, 1].double()
    torch.testing.assert_close(centre, torch.zeros(2, dtype=torch.float64), atol=1e-6, rtol=0)


def test_the_same_tilt_keystones_a_narrow_view_less():
    # A 115 m view seen from high up spans a small part of the camera's field: the residual is
    # mostly the (removed) shift, and the keystone shrinks with tan(fov/2).
    def keystone(fov_deg):
        t = math.tan(math.radians(fov_deg) / 2)
        grid = camera_residual.source_grid(32, one(0.0), one(math.radians(5.0)), one(t), one(0.0))[0]
        return float((grid[0, -1, 0] - grid[0, 0, 0]) / (grid[-1, -1, 0] - grid[-1, 0, 0])) - 1
    assert abs(keystone(20.0)) < abs(keystone(60.0)) / 2


def test_the_edge_distortion_moves_the_edge_midpoints_by_that_share_of_the_half_width():
    size = 64
    grid = camera_residual.source_grid(size, one(0.0), one(0.0), one(0.4), one(0.05))[0].double()
    g = 1 - 1 / size  # the outermost pixel centre
    row = size // 2  # the pixel centres nearest the horizontal axis
    y = (row + 0.5) / size * 2 - 1
    assert abs(float(grid[row, -1, 0]) - g * (1 + 0.05 * (g * g + y * y))) < 1e-6
    assert float(grid[row, -1, 0]) > g  # barrel: samples from further out
