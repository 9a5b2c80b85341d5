import copy

import pytest
import torch

from train.core.config import DEFAULTS
from train.embedding import photometric

OPERATIONS = ("colour", "exposure", "contrast", "shadow", "haze", "blur", "noise", "grey", "jpeg")


def config(**overrides) -> dict:
    """The defaults with every operation off, then ``overrides``."""
    cfg = copy.deepcopy(DEFAULTS["data"]["photometric"])
    cfg.update({f"p_{name}": 0.0 for name in OPERATIONS})
    cfg.update(overrides)
    return cfg


def views(n=6, size=32, seed=0) -> torch.Tensor:
    generator = torch.Generator().manual_seed(seed)
    return torch.rand(n, 3, size, size, generator=generator) * 200 + 20


def test_every_probability_zero_is_the_identity():
    x = views()
    torch.testing.assert_close(photometric.augment(x, config(), torch.Generator().manual_seed(1)), x)


def test_defaults_change_views_within_range_and_are_seeded():
    x = views(n=32)
    cfg = DEFAULTS["data"]["photometric"]
    a = photometric.augment(x, cfg, torch.Generator().manual_seed(3))
    b = photometric.augment(x, cfg, torch.Generator().manual_seed(3))
    c = photometric.augment(x, cfg, torch.Generator().manual_seed(4))
    assert a.shape == x.shape and 0 <= a.min() and a.max() <= 255
    torch.testing.assert_close(a, b)
    assert not torch.allclose(a, c)
    changed = (a - x).abs().flatten(1).mean(1) > 1.0
    assert changed.double().mean() > 0.9  # P(no operation) ≈ 1.3% at the defaults


def test_contrast_scales_deviations_about_each_views_mean():
    x = views()
    out = photometric.contrast(x, config(p_contrast=1.0, contrast=[0.5, 0.5]), torch.Generator())
    grey_mean = (x * photometric.LUMA).sum(1, keepdim=True).mean(dim=(2, 3), keepdim=True)
    torch.testing.assert_close(out - grey_mean, 0.5 * (x - grey_mean))


def test_grey_makes_the_channels_equal():
    out = photometric.grey(views(), config(p_grey=1.0), torch.Generator())
    torch.testing.assert_close(out[:, 0], out[:, 1])
    torch.testing.assert_close(out[:, 1], out[:, 2])


def test_blur_removes_high_frequencies_and_keeps_the_mean():
    x = views(size=48)
    out = photometric.blur(x, config(p_blur=1.0, blur_sigma_px=[1.5, 2.0]), torch.Generator())
    def roughness(v):
        return (v[..., 1:, :] - v[..., :-1, :]).abs().mean()
    assert roughness(out) < 0.3 * roughness(x)
    assert out.mean().item() == pytest.approx(x.mean().item(), rel=0.02)


def test_noise_adds_its_sigma_to_a_flat_view():
    flat = torch.full((4, 3, 64, 64), 128.0)
    out = photometric.noise(flat, config(p_noise=1.0, noise_sigma=[5.0, 5.0]), torch.Generator())
    assert out.std().item() == pytest.approx(5.0, rel=0.05)


def test_haze_pulls_towards_the_airlight():
    dark = torch.full((4, 3, 16, 16), 10.0)
    out = photometric.haze(dark, config(p_haze=1.0, haze_transmission=[0.5, 0.5],
                                        airlight=[200.0, 200.0]), torch.Generator())
    # t ∈ [0.5, 0.7]: 10·t + A·(1 − t) with A within 200 ± 10.
    assert 60 < out.min() and out.max() < 110


def test_shadow_only_darkens():
    x = views()
    out = photometric.shadow(x, config(p_shadow=1.0), torch.Generator().manual_seed(2))
    assert (out <= x + 1e-4).all() and (out < x - 1).any()


def test_jpeg_at_low_quality_loses_detail():
    x = views(size=64)
    out = photometric.jpeg(x, config(p_jpeg=1.0, jpeg_quality=[5, 5]), torch.Generator())
    assert 5 < (out - x).abs().mean() and out.mean().item() == pytest.approx(x.mean().item(), rel=0.1)
