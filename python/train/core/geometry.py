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


def view_window(raster: torch.Tensor, transform: GeoTransform, x: float, y: float, footprint: float,
                margin_px: int = 2) -> tuple[torch.Tensor, GeoTransform]:
    """The square of ``raster`` (C, H, W, any dtype) that views centred at (x, y) (metres) of
    ``footprint`` at any yaw can sample, as float32 with zeros beyond the raster, and where it
    lies. Its side depends only on the footprint, so the windows of many centres stack.
    Rendering from it gives the views that rendering from the whole raster gives (to float32
    rounding of the sampling coordinates): a view reaches footprint/√2 from its centre, and the
    margin covers bilinear sampling's neighbours. So a grid over a mosaic needs floats only for
    the windows of one batch."""
    channels, height, width = raster.shape
    reach = footprint / math.sqrt(2) / transform.gsd + margin_px
    side = math.ceil(2 * reach) + 1
    col, row = transform.world_to_pixel(x, y)
    left, top = math.floor(col - reach), math.floor(row - reach)
    window = torch.zeros(channels, side, side, dtype=torch.float32)
    rows = slice(max(top, 0), min(top + side, height))
    cols = slice(max(left, 0), min(left + side, width))
    if rows.start < rows.stop and cols.start < cols.stop:
        window[:, rows.start - top:rows.stop - top, cols.start - left:cols.stop - left] = raster[:, rows, cols]
    return window, GeoTransform(*transform.pixel_to_world(left, top), transform.gsd)


def render_node_views(raster: torch.Tensor, transform: GeoTransform, x, y, yaws, footprint: float,
                      out_px: int) -> torch.Tensor:
    """Views at every yaw of ``yaws`` around each centre (x_i, y_i): (N·Θ, C, out_px, out_px),
    centre-major, each centre's from its own :func:`view_window`, so a centre's views do not
    depend on which other centres share the batch. One sampling call: a centre's Θ sampling
    grids are stacked along the height of one output."""
    windows, x_local, y_local = [], [], []
    for cx, cy in zip(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)):
        window, where = view_window(raster, transform, float(cx), float(cy), footprint)
        windows.append(window)
        x_local.append(cx - where.x0)
        y_local.append(cy - where.y0)
    windows = torch.stack(windows)
    n, channels, side, orientations = len(windows), windows.shape[1], windows.shape[-1], len(yaws)
    local = GeoTransform(0.0, 0.0, transform.gsd)  # each window's own frame, its corner at the origin
    theta = view_affines((side, side), local, np.repeat(x_local, orientations), np.repeat(y_local, orientations),
                         np.tile(np.asarray(yaws, dtype=np.float64), n), footprint)
    grid = F.affine_grid(theta.to(torch.float32), [n * orientations, channels, out_px, out_px], align_corners=False)
    views = F.grid_sample(windows, grid.reshape(n, orientations * out_px, out_px, 2), mode="bilinear",
                          padding_mode="zeros", align_corners=False)
    return (views.reshape(n, channels, orientations, out_px, out_px).transpose(1, 2)
            .reshape(n * orientations, channels, out_px, out_px))


def wrap_angle(angle):
    """Wrap radians (float, numpy array or tensor) to (-pi, pi]."""
    return math.pi - (math.pi - angle) % (2 * math.pi)
