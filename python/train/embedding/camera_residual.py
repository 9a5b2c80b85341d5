"""Camera-geometry augmentation of the aerial branch: what rectification leaves behind (issue 19, item 5).

The node undistorts each frame with the camera's calibration and turns it to nadir with the
autopilot's roll and pitch (aerloc::NadirRectifier). The view the image branch then sees is the
training crop's geometry only up to two residuals:
- an attitude error (the autopilot's roll and pitch noise and latency, or no attitude at all),
  whose homography K·R·K⁻¹ shifts the view and, at a wide field of view, keystones it;
- a calibration error, a leftover radial distortion.

The shift part is already covered by the sampler's shift augmentation, so each warp here is
re-centred: the optical axis stays at the view's centre, and only the keystone and the lens
residual remain. Both depend on the view's own field of view, because a 115 m working view spans
2·atan(57.6 m / altitude) of the camera's field: 60° at 100 m, 22° at 300 m. The field of view
is therefore drawn per view too.

Views are (N, 3, S, S) float tensors in 0–255, and only the aerial branch is warped: the map
tile is the ground truth. Parameters come from a seeded :class:`torch.Generator`, so a resumed
run draws the same batches. Keys and defaults: ``data.camera_residual`` in
:data:`train.core.config.DEFAULTS`.
"""
from __future__ import annotations

import math

import torch
import torch.nn.functional as F


def _uniform(n: int, lo: float, hi: float, generator: torch.Generator) -> torch.Tensor:
    return lo + (hi - lo) * torch.rand(n, generator=generator, dtype=torch.float64)


def rotation(roll: torch.Tensor, pitch: torch.Tensor) -> torch.Tensor:
    """(N, 3, 3) camera rotations: pitch about the view's x axis after roll about its y axis."""
    n = roll.shape[0]
    cr, sr, cp, sp = roll.cos(), roll.sin(), pitch.cos(), pitch.sin()
    zero, one = torch.zeros(n, dtype=roll.dtype), torch.ones(n, dtype=roll.dtype)
    r_y = torch.stack([cr, zero, sr, zero, one, zero, -sr, zero, cr], 1).view(n, 3, 3)
    r_x = torch.stack([one, zero, zero, zero, cp, -sp, zero, sp, cp], 1).view(n, 3, 3)
    return r_x @ r_y


def source_grid(size: int, roll: torch.Tensor, pitch: torch.Tensor, tan_half_fov: torch.Tensor,
                edge_distortion: torch.Tensor) -> torch.Tensor:
    """The (N, size, size, 2) sampling grid of F.grid_sample (align_corners=False; x then y in
    [−1, 1]) that warps nadir views into views seen with a residual rotation (roll, pitch) of a
    pinhole camera whose view spans ±atan(tan_half_fov). It also applies a radial distortion that
    moves the edge midpoints outwards by ``edge_distortion`` of the half-width (negative:
    inwards), and it is re-centred so that the view's centre stays put."""
    n = roll.shape[0]
    g = (torch.arange(size, dtype=torch.float64) + 0.5) / size * 2 - 1  # pixel centres
    gy, gx = torch.meshgrid(g, g, indexing="ij")
    k = edge_distortion.view(n, 1, 1)
    stretch = 1 + k * (gx * gx + gy * gy)
    t = tan_half_fov.view(n, 1, 1)
    rays = torch.stack([gx * stretch * t, gy * stretch * t, torch.ones(n, size, size, dtype=g.dtype)], -1)
    r = rotation(roll, pitch)
    turned = torch.einsum("nij,nhwj->nhwi", r, rays)
    projected = turned[..., :2] / turned[..., 2:]
    axis = (r[:, :2, 2] / r[:, 2:, 2]).view(n, 1, 1, 2)  # where the optical axis lands
    return ((projected - axis) / t.unsqueeze(-1)).float()


def augment(views: torch.Tensor, cfg: dict, generator: torch.Generator) -> torch.Tensor:
    """With probability ``cfg['p']`` per view, warp it by a residual tilt of roll and pitch each
    U(±tilt_deg), on a field of view U(fov_deg), with an edge distortion U(±edge_distortion)."""
    n, _, size, _ = views.shape
    chosen = torch.rand(n, generator=generator) < cfg["p"]
    tilt = math.radians(cfg["tilt_deg"])
    roll = _uniform(n, -tilt, tilt, generator)
    pitch = _uniform(n, -tilt, tilt, generator)
    lo, hi = cfg["fov_deg"]
    tan_half_fov = torch.tan(torch.deg2rad(_uniform(n, lo, hi, generator)) / 2)
    edge = _uniform(n, -cfg["edge_distortion"], cfg["edge_distortion"], generator)
    rows = torch.nonzero(chosen).flatten()
    if rows.numel() == 0:
        return views
    out = views.clone()
    grid = source_grid(size, roll[rows], pitch[rows], tan_half_fov[rows], edge[rows])
    # Reflection at the border: after the re-centring, only a few edge pixels sample outside.
    out[rows] = F.grid_sample(views[rows], grid, mode="bilinear", padding_mode="reflection",
                              align_corners=False)
    return out
