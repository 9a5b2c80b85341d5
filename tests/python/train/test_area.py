import numpy as np
import pytest
import yaml
from PIL import Image

from train.area import TILE_PX, build_mosaics, data_root, load_area, main


def test_tiles_are_laid_out_row_by_row_aerial_and_map_alike():
    tiles = ["val/1.jpg", "val/2.jpg", "val/3.jpg"]
    aerial, cartographic = build_mosaics(tiles, columns=2, root=data_root())
    assert aerial.shape == cartographic.shape == (2 * TILE_PX, 2 * TILE_PX, 3)
    third = np.asarray(Image.open(data_root() / "val/3.jpg").convert("RGB"))
    np.testing.assert_array_equal(aerial[TILE_PX:, :TILE_PX], third[:, :TILE_PX])
    np.testing.assert_array_equal(cartographic[TILE_PX:, :TILE_PX], third[:, TILE_PX:])
    assert not aerial[TILE_PX:, TILE_PX:].any()  # the empty slot stays black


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


def test_missing_tile_is_a_one_line_error(tmp_path, capsys):
    spec = {"name": "t", "tiles": ["val/does-not-exist.jpg"], "columns": 1, "crs": "EPSG:32618",
            "origin": [0.0, 0.0], "gsd": 0.9}
    (tmp_path / "spec.yaml").write_text(yaml.safe_dump(spec))
    assert main(["--spec", str(tmp_path / "spec.yaml"), "--out", str(tmp_path / "area")]) == 1
    error = capsys.readouterr().err
    assert "tile not found" in error and error.count("\n") == 1
    assert not (tmp_path / "area" / "area.yaml").exists()
