"""Photometric and degradation augmentation of the aerial branch (issue 13, item 2).

The aerial camera sees the ground under other light, white balance, haze, focus and compression
than the imagery the map was paired with; the map does not change. So only the image branch's
views are augmented, batched on (N, 3, S, S) float tensors in 0–255, each operation applied to
each view with its own probability and parameters from :class:`torch.Generator` (seeded, so a
resumed run draws the same batches). The keys and defaults: ``data.photometric`` in
:data:`train.core.config.DEFAULTS`.

The ranges are wider than the evaluation's appearance variants (train.appearance:
colour gains 0.8–1.15 and saturation 0.6 (here 0.74–1.35 and 0.3–1.5), exposure gain 0.6–1.3, contrast 0.5, haze
transmission 0.55–0.8, blur σ 1.25 px at this resolution, JPEG quality 8 of the mosaic) and the
operations differ in form (per-view statistics, a linear haze ramp instead of a smooth noise
field, JPEG of the rendered view instead of the mosaic), so the variants stay a test of
generalisation, not of memory.
"""
from __future__ import annotations

import io
import math

import numpy as np
import torch
import torch.nn.functional as F
from PIL import Image

LUMA = torch.tensor([0.299, 0.587, 0.114]).view(1, 3, 1, 1)


def _uniform(n: int, bounds, generator: torch.Generator) -> torch.Tensor:
    lo, hi = bounds
    return lo + (hi - lo) * torch.rand(n, generator=generator)


def _chosen(n: int, p: float, generator: torch.Generator) -> torch.Tensor:
    """(n, 1, 1, 1) bool: which views get an operation of probability p."""
    return (torch.rand(n, generator=generator) < p).view(n, 1, 1, 1)


def colour(x, cfg, g):
    """White balance (log-uniform per-channel gains) and saturation about the luma."""
    n = len(x)
    gains = torch.exp((torch.rand(n, 3, generator=g) * 2 - 1) * cfg["gain_log_range"])
    out = x * gains.view(n, 3, 1, 1)
    grey = (out * LUMA).sum(1, keepdim=True)
    out = grey + _uniform(n, cfg["saturation"], g).view(n, 1, 1, 1) * (out - grey)
    return torch.where(_chosen(n, cfg["p_colour"], g), out, x)


def exposure(x, cfg, g):
    """Gamma, then gain and offset: over- and under-exposure, low sun."""
    n = len(x)
    gamma = _uniform(n, cfg["gamma"], g).view(n, 1, 1, 1)
    out = 255 * (x.clamp(0, 255) / 255) ** gamma
    out = (out * _uniform(n, cfg["exposure_gain"], g).view(n, 1, 1, 1)
           + _uniform(n, cfg["exposure_offset"], g).view(n, 1, 1, 1))
    return torch.where(_chosen(n, cfg["p_exposure"], g), out, x)


def contrast(x, cfg, g):
    """Contrast about each view's own mean grey level: flat or hard light."""
    n = len(x)
    mean = (x * LUMA).sum(1, keepdim=True).mean(dim=(2, 3), keepdim=True)
    out = mean + _uniform(n, cfg["contrast"], g).view(n, 1, 1, 1) * (x - mean)
    return torch.where(_chosen(n, cfg["p_contrast"], g), out, x)


def _ramp(n: int, size: int, g: torch.Generator) -> torch.Tensor:
    """(n, 1, S, S) in [0, 1]: a linear ramp across the view in a random direction."""
    angle = torch.rand(n, generator=g) * 2 * math.pi
    coords = torch.linspace(-0.5, 0.5, size)
    u = (coords.view(1, 1, size) * torch.cos(angle).view(n, 1, 1)
         + coords.view(1, size, 1) * torch.sin(angle).view(n, 1, 1))
    return (u / math.sqrt(0.5) + 1).div(2).clamp(0, 1).unsqueeze(1)


def shadow(x, cfg, g):
    """A soft-edged cast shadow: one side of a random line darkened by a random gain."""
    n, _, size, _ = x.shape
    edge = ((_ramp(n, size, g) - _uniform(n, (0.25, 0.75), g).view(n, 1, 1, 1)) * 12).sigmoid()
    gain = _uniform(n, cfg["shadow_gain"], g).view(n, 1, 1, 1)
    out = x * (1 - edge * (1 - gain))
    return torch.where(_chosen(n, cfg["p_shadow"], g), out, x)


def haze(x, cfg, g):
    """I·t + A·(1 − t), the transmission t varying linearly across the view, A a bright,
    slightly tinted airlight."""
    n, _, size, _ = x.shape
    lo = _uniform(n, cfg["haze_transmission"], g).view(n, 1, 1, 1)
    hi = torch.minimum(lo + 0.2 * torch.rand(n, 1, 1, 1, generator=g), torch.ones(1))
    t = lo + (hi - lo) * _ramp(n, size, g)
    airlight = (_uniform(n, cfg["airlight"], g).view(n, 1, 1, 1)
                + torch.empty(n, 3, 1, 1).uniform_(-10, 10, generator=g))
    out = x * t + airlight * (1 - t)
    return torch.where(_chosen(n, cfg["p_haze"], g), out, x)


def blur(x, cfg, g):
    """Gaussian blur of random σ (pixels of the view): defocus, motion, a coarser sensor."""
    n, _, size, _ = x.shape
    chosen = _chosen(n, cfg["p_blur"], g).view(n)
    sigma = _uniform(n, cfg["blur_sigma_px"], g)
    if not chosen.any():
        return x
    out = x.clone()
    radius = int(math.ceil(3 * cfg["blur_sigma_px"][1]))
    offsets = torch.arange(-radius, radius + 1, dtype=x.dtype)
    rows = torch.nonzero(chosen).flatten()
    kernel = torch.exp(-0.5 * (offsets.view(1, -1) / sigma[rows].view(-1, 1)) ** 2)
    kernel = kernel / kernel.sum(1, keepdim=True)  # (m, 2r+1), one per chosen view
    m = len(rows)
    # Separable convolution with a per-view kernel: views as groups, channels folded in.
    views = x[rows].reshape(1, m * 3, size, size)
    weights = kernel.repeat_interleave(3, dim=0)
    views = F.pad(views, (radius, radius, radius, radius), mode="reflect")
    views = F.conv2d(views, weights.view(m * 3, 1, 1, -1), groups=m * 3)
    views = F.conv2d(views, weights.view(m * 3, 1, -1, 1), groups=m * 3)
    out[rows] = views.view(m, 3, size, size)
    return out


def noise(x, cfg, g):
    """Additive Gaussian sensor noise of random σ (grey levels)."""
    n = len(x)
    sigma = _uniform(n, cfg["noise_sigma"], g).view(n, 1, 1, 1)
    out = x + sigma * torch.randn(x.shape, generator=g)
    return torch.where(_chosen(n, cfg["p_noise"], g), out, x)


def grey(x, cfg, g):
    """A monochrome camera (the node accepts GRAY8 frames and replicates them)."""
    n = len(x)
    out = (x * LUMA).sum(1, keepdim=True).expand_as(x)
    return torch.where(_chosen(n, cfg["p_grey"], g), out, x)


def jpeg(x, cfg, g):
    """JPEG re-compression of the view at a random quality (PIL, libjpeg)."""
    n = len(x)
    chosen = _chosen(n, cfg["p_jpeg"], g).view(n)
    lo, hi = cfg["jpeg_quality"]
    quality = torch.randint(lo, hi + 1, (n,), generator=g)
    out = x.clone()
    for row in torch.nonzero(chosen).flatten().tolist():
        pixels = x[row].clamp(0, 255).round().byte().permute(1, 2, 0).numpy()
        buffer = io.BytesIO()
        Image.fromarray(pixels).save(buffer, format="JPEG", quality=int(quality[row]))
        decoded = np.asarray(Image.open(buffer).convert("RGB"))
        out[row] = torch.from_numpy(decoded.copy()).permute(2, 0, 1).to(x.dtype)
    return out


# Light and atmosphere first, then the optics and the sensor, then compression.
OPERATIONS = (colour, exposure, contrast, shadow, haze, blur, noise, grey, jpeg)


def augment(views: torch.Tensor, cfg: dict, generator: torch.Generator) -> torch.Tensor:
    """Photometric augmentation of aerial views (N, 3, S, S) in 0–255; returns 0–255."""
    out = views
    for operation in OPERATIONS:
        out = operation(out, cfg, generator).clamp(0, 255)
    return out
