"""Appearance-change variants (train.appearance): deterministic, aerial side only."""
from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image

from train.sim.appearance import VARIANTS, apply_variant, main, resolve, write_variant_area
from train.sim.area import load_area

DEMO = Path(__file__).resolve().parents[4] / "demo"


@pytest.fixture(scope="module")
def aerial():
    return load_area(DEMO).aerial[:600, :600].copy()


def high_frequency(image):
    grey = image.astype(float).mean(2)
    return np.abs(np.diff(grey, axis=1)).mean()


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_every_variant_is_deterministic_and_changes_the_image(aerial, name):
    first, again = apply_variant(aerial, name), apply_variant(aerial, name)
    assert first.shape == aerial.shape and first.dtype == np.uint8
    np.testing.assert_array_equal(first, again)
    assert np.abs(first.astype(int) - aerial.astype(int)).mean() > 2


def test_each_variant_does_what_it_says(aerial):
    grey = lambda image: image.astype(float).mean(2)  # noqa: E731
    assert grey(apply_variant(aerial, "bright")).mean() > grey(aerial).mean() + 20
    assert grey(apply_variant(aerial, "dark")).mean() < grey(aerial).mean() - 20
    assert grey(apply_variant(aerial, "contrast")).std() < 0.6 * grey(aerial).std()
    hazy = apply_variant(aerial, "haze")
    assert hazy.astype(float).mean() > aerial.astype(float).mean() + 30 and grey(hazy).std() < grey(aerial).std()
    assert high_frequency(apply_variant(aerial, "blur")) < 0.5 * high_frequency(aerial)
    colour = apply_variant(aerial, "colour").astype(float)
    assert colour[..., 2].mean() < aerial[..., 2].mean() - 5  # bluish channel attenuated
    assert colour[..., 0].mean() / colour[..., 2].mean() > 1.2 * aerial[..., 0].mean() / aerial[..., 2].mean()  # warm cast
    jpeg = apply_variant(aerial, "jpeg")
    assert 2 < np.abs(jpeg.astype(int) - aerial.astype(int)).mean() < 30  # artefacts, same picture


def test_haze_field_depends_on_its_seed(aerial):
    haze = dict(VARIANTS["haze"][0])
    other = [dict(haze, seed=haze["seed"] + 1)]
    assert not np.array_equal(apply_variant(aerial, [haze]), apply_variant(aerial, other))


def test_custom_operation_lists_and_bad_variants(aerial):
    custom = [{"op": "brightness", "gain": 1.0, "offset": 10}, {"op": "blur", "sigma_px": 1.0}]
    assert apply_variant(aerial, custom).mean() > aerial.mean() + 5
    assert resolve("none") == [] and np.array_equal(apply_variant(aerial, "none"), aerial)
    with pytest.raises(ValueError, match="unknown appearance variant"):
        resolve("fog")
    with pytest.raises(ValueError, match="unknown appearance operation"):
        resolve([{"op": "rain"}])
    with pytest.raises(ValueError, match="brightness"):
        apply_variant(aerial, [{"op": "brightness", "gamma": 2}])


def test_variant_area_changes_the_aerial_side_only(tmp_path):
    write_variant_area(DEMO, "haze", tmp_path / "hazy", "haze")
    base, hazy = load_area(DEMO), load_area(tmp_path / "hazy")
    np.testing.assert_array_equal(hazy.map, base.map)
    assert (tmp_path / "hazy" / "map.jpg").read_bytes() == (DEMO / "map.jpg").read_bytes()
    np.testing.assert_array_equal(hazy.aerial, apply_variant(base.aerial, "haze"))
    assert hazy.transform == base.transform and hazy.crs == base.crs
    description = yaml.safe_load((tmp_path / "hazy" / "area.yaml").read_text())
    assert description["appearance"]["variant"] == "haze"
    assert sorted(p.name for p in (tmp_path / "hazy").iterdir()) == ["aerial.png", "area.yaml", "map.jpg"]


def test_cli_bad_input_is_one_line(tmp_path, capsys):
    assert main(["--area", str(DEMO), "--variant", "fog", "--out", str(tmp_path / "x")]) == 1
    error = capsys.readouterr().err.strip()
    assert "fog" in error and len(error.splitlines()) == 1
    assert main(["--area", str(tmp_path / "nowhere"), "--variant", "haze", "--out", str(tmp_path / "y")]) == 1
    assert not (tmp_path / "y").exists()
    assert Image  # PIL is what writes the variants
