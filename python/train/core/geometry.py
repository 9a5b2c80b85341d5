"""Rendering of camera-like views from north-up rasters (docs/conventions.md).

One function, :func:`render_views`, produces every crop aerloc uses: training pairs, the map
crops of the descriptor grid and the simulator's camera images. Sharing it guarantees that the
image branch and the map branch see the world through the same geometry.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F


@dataclass(frozen=True)
class GeoTransform:
    """North-up GDAL geotransform (x0, gsd, 0, y0, 0, -gsd): the top-left corner of pixel
    (col, row) lies at (x0 + col*gsd, y0 - row*gsd)."""

    x0: float
    y0: float
    gsd: float  # metres per pixel

    def pixel_to_world(self, col, row):
        return self.x0 + col * self.gsd, self.y0 - row * self.gsd

    def world_to_pixel(self, x, y):
        return (x - self.x0) / self.gsd, (self.y0 - y) / self.gsd

    def extent_m(self, shape) -> tuple[float, float]:
        """Ground width and height in metres of a raster of ``shape`` (H, W, ...)."""
        return shape[1] * self.gsd, shape[0] * self.gsd

    def downsampled(self, factor: int) -> "GeoTransform":
        return GeoTransform(self.x0, self.y0, self.gsd * factor)


def view_affines(raster_hw, transform: GeoTransform, x, y, yaw, footprint) -> torch.Tensor:
    """Affine matrices (N, 2, 3) for ``F.affine_grid`` that map normalised output coordinates to
    normalised raster coordinates (align_corners=False).

    Output pixel at normalised (xn, yn) sees body point x_b = -yn*h, y_b = -xn*h (h = half
    the footprint), i.e. world point p + R(yaw) (x_b, y_b)."""
    height, width = raster_hw
    x, y, yaw, footprint = (torch.as_tensor(v, dtype=torch.float64) for v in (x, y, yaw, footprint))
    x, y, yaw, footprint = torch.broadcast_tensors(x, y, yaw, footprint)
    half = footprint / 2
    sin, cos = torch.sin(yaw), torch.cos(yaw)
    ax = 2.0 / (transform.gsd * width)
    ay = 2.0 / (transform.gsd * height)
    theta = torch.empty(x.shape + (2, 3), dtype=torch.float64)
    theta[..., 0, 0] = ax * half * sin
    theta[..., 0, 1] = -ax * half * cos
    theta[..., 0, 2] = ax * (x - transform.x0) - 1.0
    theta[..., 1, 0] = ay * half * cos
    theta[..., 1, 1] = ay * half * sin
    theta[..., 1, 2] = ay * (transform.y0 - y) - 1.0
    return theta.reshape(-1, 2, 3)


def render_views(raster: torch.Tensor, transform: GeoTransform, x, y, yaw, footprint,
                 out_px: int) -> torch.Tensor:
    """Render N square views of ``out_px`` pixels from ``raster`` (C, H, W, float).

    x, y: view centres in the map frame (metres); yaw: radians, ENU; footprint: ground side
    of each view in metres. Scalars broadcast. Outside the raster the views are zero.
    Returns (N, C, out_px, out_px) in the raster's dtype."""
    theta = view_affines(raster.shape[-2:], transform, x, y, yaw, footprint)
    n = theta.shape[0]
    grid = F.affine_grid(theta.to(raster.dtype), [n, raster.shape[0], out_px, out_px],
                         align_corners=False)
    source = raster.unsqueeze(0).expand(n, -1, -1, -1)
    return F.grid_sample(source, grid, mode="bilinear", padding_mode="zeros", align_corners=False)


def view_window(raster: torch.Tensor, transform: GeoTransform, x, y, footprint,
                margin_px: int = 2) -> tuple[torch.Tensor, GeoTransform]:
    """The part of ``raster`` (C, H, W, any dtype) that views centred at x, y (metres) of
    ``footprint`` at any yaw can sample, as float32, and where it lies. Rendering from it gives
    the views that rendering from the whole raster gives (to float32 rounding of the sampling
    coordinates): a view reaches footprint/√2 from its centre, and the margin covers bilinear
    sampling's neighbours. So a grid over a mosaic needs floats only for one batch's window."""
    height, width = raster.shape[-2:]
    reach = float(np.max(footprint)) / math.sqrt(2) / transform.gsd + margin_px
    col, row = transform.world_to_pixel(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
    left = int(np.clip(math.floor(np.min(col) - reach), 0, width - 1))
    right = int(np.clip(math.ceil(np.max(col) + reach), left + 1, width))
    top = int(np.clip(math.floor(np.min(row) - reach), 0, height - 1))
    bottom = int(np.clip(math.ceil(np.max(row) + reach), top + 1, height))
    x0, y0 = transform.pixel_to_world(left, top)
    return (raster[..., top:bottom, left:right].to(torch.float32),
            GeoTransform(x0, y0, transform.gsd))


def wrap_angle(angle):
    """Wrap radians (float, numpy array or tensor) to (-pi, pi]."""
    return math.pi - (math.pi - angle) % (2 * math.pi)
