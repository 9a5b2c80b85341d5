from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image

from train.sim.area import (TILE_PX, build_mosaics, check_spec, data_root, load_area, load_area_map, main,
                            pick_tiles)


def test_tiles_are_laid_out_row_by_row_aerial_and_map_alike():
    tiles = ["val/1.jpg", "val/2.jpg", "val/3.jpg"]
    aerial, cartographic = build_mosaics(tiles, columns=2, root=data_root())
    assert aerial.shape == cartographic.shape == (2 * TILE_PX, 2 * TILE_PX, 3)
    third = np.asarray(Image.open(data_root() / "val/3.jpg").convert("RGB"))
    np.testing.assert_array_equal(aerial[TILE_PX:, :TILE_PX], third[:, :TILE_PX])
    np.testing.assert_array_equal(cartographic[TILE_PX:, :TILE_PX], third[:, TILE_PX:])
    assert not aerial[TILE_PX:, TILE_PX:].any()  # the empty slot stays black


def test_mirrored_tiles_are_laid_mirrored_aerial_and_map_alike():
    pair = np.asarray(Image.open(data_root() / "val/3.jpg").convert("RGB"))
    aerial_half, map_half = pair[:, :TILE_PX], pair[:, TILE_PX:]
    expected = {"flip_lr": lambda a: a[:, ::-1], "flip_ud": lambda a: a[::-1],
                "transpose": lambda a: np.swapaxes(a, 0, 1), "transverse": lambda a: np.rot90(a, 2).swapaxes(0, 1)}
    for reflection, mirror in expected.items():
        aerial, cartographic = build_mosaics([f"val/3.jpg:{reflection}"], columns=1, root=data_root())
        np.testing.assert_array_equal(aerial, mirror(aerial_half))
        np.testing.assert_array_equal(cartographic, mirror(map_half))
        # A reflection, not a rotation: no quarter turn of the tile is the same image.
        assert not any(np.array_equal(cartographic, np.rot90(map_half, k)) for k in range(4))
    # The anti-diagonal mirror sends the top-left pixel to the bottom-right.
    transverse = build_mosaics(["val/3.jpg:transverse"], columns=1, root=data_root())[1]
    np.testing.assert_array_equal(transverse[-1, -1], map_half[0, 0])
    with pytest.raises(ValueError, match="unknown reflection 'rot90'"):
        check_spec({"name": "t", "tiles": ["val/3.jpg:rot90"], "columns": 1, "crs": "EPSG:32618",
                    "origin": [0.0, 0.0], "gsd": 0.9})


def test_area_tool_writes_a_loadable_area(tmp_path):
    spec = {"name": "t", "tiles": ["val/5.jpg", "val/6.jpg"], "columns": 2, "crs": "EPSG:32618",
            "origin": [100.0, 900.0], "gsd": 0.9}
    (tmp_path / "spec.yaml").write_text(yaml.safe_dump(spec))
    assert main(["--spec", str(tmp_path / "spec.yaml"), "--out", str(tmp_path / "area")]) == 0
    area = load_area(tmp_path / "area")
    assert area.aerial.shape == (TILE_PX, 2 * TILE_PX, 3)
    assert area.size_m == pytest.approx((1080.0, 540.0))
    assert (area.transform.x0, area.transform.y0, area.transform.gsd, area.crs) == (100.0, 900.0, 0.9, "EPSG:32618")
    raster, transform = area.raster("map", factor=2)
    assert raster.shape == (3, TILE_PX // 2, TILE_PX) and transform.gsd == pytest.approx(1.8)
    # The grid tool's read: the same map, transform and CRS without the aerial mosaic.
    cartographic, map_transform, crs = load_area_map(tmp_path / "area")
    np.testing.assert_array_equal(cartographic, area.map)
    assert (map_transform, crs) == (area.transform, area.crs)


def test_an_area_larger_than_pils_bomb_guard_loads_up_to_the_areas_own_bound(tmp_path, monkeypatch):
    # Scaled down: PIL's guard at 100 px (it refuses beyond 200), an area's bound at 720 000 px.
    # The two-tile area (720 000 px) loads, one pixel less of bound refuses it, and PIL's guard
    # is restored after each read.
    import train.sim.area as area_module

    spec = {"name": "t", "tiles": ["val/5.jpg", "val/6.jpg"], "columns": 2, "crs": "EPSG:32618",
            "origin": [100.0, 900.0], "gsd": 0.9}
    (tmp_path / "spec.yaml").write_text(yaml.safe_dump(spec))
    assert main(["--spec", str(tmp_path / "spec.yaml"), "--out", str(tmp_path / "area")]) == 0
    monkeypatch.setattr(Image, "MAX_IMAGE_PIXELS", 100)
    with pytest.raises(Image.DecompressionBombError):
        Image.open(tmp_path / "area" / "map.jpg")
    monkeypatch.setattr(area_module, "AREA_MAX_PIXELS", 2 * TILE_PX * TILE_PX)
    assert load_area(tmp_path / "area").map.shape == (TILE_PX, 2 * TILE_PX, 3)
    assert Image.MAX_IMAGE_PIXELS == 100
    monkeypatch.setattr(area_module, "AREA_MAX_PIXELS", 2 * TILE_PX * TILE_PX - 1)
    with pytest.raises(ValueError, match="more than an area's"):
        load_area(tmp_path / "area")
    assert Image.MAX_IMAGE_PIXELS == 100


def test_missing_tile_is_a_one_line_error(tmp_path, capsys):
    spec = {"name": "t", "tiles": ["val/does-not-exist.jpg"], "columns": 1, "crs": "EPSG:32618",
            "origin": [0.0, 0.0], "gsd": 0.9}
    (tmp_path / "spec.yaml").write_text(yaml.safe_dump(spec))
    assert main(["--spec", str(tmp_path / "spec.yaml"), "--out", str(tmp_path / "area")]) == 1
    error = capsys.readouterr().err
    assert "tile not found" in error and error.count("\n") == 1
    assert not (tmp_path / "area" / "area.yaml").exists()


AREA_SPECS = Path(__file__).resolve().parents[4] / "python" / "train" / "configs" / "areas"


def test_evaluation_areas_are_disjoint_val_patchworks_of_at_least_25_km2():
    demo = yaml.safe_load((Path(__file__).resolve().parents[4] / "demo" / "spec.yaml").read_text())["tiles"]
    seen = set(demo)
    specs = sorted(AREA_SPECS.glob("*.yaml"))
    assert len(specs) >= 3
    for path in specs:
        spec = yaml.safe_load(path.read_text())
        check_spec(spec)
        tiles = spec["tiles"]
        assert all(tile.startswith("val/") for tile in tiles), path  # never training tiles
        assert not seen & set(tiles), f"{path.name} shares tiles with demo/ or another area"
        seen |= set(tiles)
        rows = len(tiles) // spec["columns"]
        area_km2 = (spec["columns"] * 600 * spec["gsd"]) * (rows * 600 * spec["gsd"]) / 1e6
        assert area_km2 >= 25, (path.name, area_km2)
        selection = dict(spec["selection"])
        assert selection.pop("exclude") == "demo/spec.yaml"
        assert pick_tiles(exclude=demo, **selection) == tiles  # reproducible from the recorded draw


def test_the_tuning_area_is_a_train_patchwork_drawn_as_recorded():
    # Node defaults are chosen over train tiles (configs/eval/tune_*.yaml) and checked on val.
    spec = yaml.safe_load((AREA_SPECS / "tune" / "train_a.yaml").read_text())
    check_spec(spec)
    assert all(tile.startswith("train/") for tile in spec["tiles"])
    assert len(spec["tiles"]) == 90 and spec["columns"] == 10
    assert pick_tiles(**spec["selection"]) == spec["tiles"]


def test_the_large_area_is_a_val_patchwork_of_at_least_150_km2_drawn_as_recorded():
    # Issue 18 item 5: it may share tiles with the 26 km² areas (it is evaluated on its own),
    # never with training.
    demo = yaml.safe_load((Path(__file__).resolve().parents[4] / "demo" / "spec.yaml").read_text())["tiles"]
    spec = yaml.safe_load((AREA_SPECS / "large" / "val_large.yaml").read_text())
    check_spec(spec)
    assert all(tile.startswith("val/") for tile in spec["tiles"]) and not set(demo) & set(spec["tiles"])
    rows = len(spec["tiles"]) // spec["columns"]
    assert (spec["columns"] * 600 * spec["gsd"]) * (rows * 600 * spec["gsd"]) / 1e6 >= 150
    selection = dict(spec["selection"])
    assert selection.pop("exclude") == "demo/spec.yaml"
    assert pick_tiles(exclude=demo, **selection) == spec["tiles"]


def test_pick_tiles_is_a_seeded_shuffle_without_the_excluded():
    first = pick_tiles("val", 20, 3, ["val/1.jpg"], 0, 10)
    assert first == pick_tiles("val", 20, 3, ["val/1.jpg"], 0, 10) and "val/1.jpg" not in first
    assert not set(first) & set(pick_tiles("val", 20, 3, ["val/1.jpg"], 10, 9))
    assert first != pick_tiles("val", 20, 4, ["val/1.jpg"], 0, 10)
    with pytest.raises(ValueError, match="pool of 19"):
        pick_tiles("val", 20, 3, ["val/1.jpg"], 10, 10)


@pytest.mark.parametrize("change, words", [
    ({"columns": 0}, "columns"),
    ({"tiles": ["val/5.jpg", "val/6.jpg", "val/7.jpg"]}, "do not fill rows"),
    ({"tiles": ["val/5.jpg", "val/5.jpg"]}, "repeated"),
    ({"origin": [1.0]}, "origin"),
])
def test_malformed_specs_are_one_line_errors(tmp_path, capsys, change, words):
    spec = {"name": "t", "tiles": ["val/5.jpg", "val/6.jpg"], "columns": 2, "crs": "EPSG:32618",
            "origin": [0.0, 0.0], "gsd": 0.9, **change}
    (tmp_path / "spec.yaml").write_text(yaml.safe_dump(spec))
    assert main(["--spec", str(tmp_path / "spec.yaml"), "--out", str(tmp_path / "a")]) == 1
    error = capsys.readouterr().err.strip()
    assert words in error and len(error.splitlines()) == 1
    assert not (tmp_path / "a").exists()
