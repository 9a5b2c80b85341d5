"""train.terrain_map: cell majority, objects in map-frame metres, the .tmap round trip and its
validation errors, the CLI on an area and on a world-file raster, and the demo file."""
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image

from train.core.geometry import GeoTransform
from train.core.raster import MapRaster
from train.sim.area import load_area
from train.terrain import terrain_map as tm
from train.terrain.classes import (BUILDING, CLASSES, OTHER, ROAD, VEGETATION, WATER, decode_map,
                                   decoding_sha256)
from train.terrain.terrain_map import (HEADER_BYTES, TerrainMap, TerrainMapError, cell_majority, main,
                                       read_terrain_map, terrain_map_of, write_terrain_map)

DEMO = Path(__file__).resolve().parents[4] / "demo"
COLOUR = {OTHER: (232, 228, 220), BUILDING: (244, 241, 236), ROAD: (252, 252, 252),
          VEGETATION: (200, 220, 172), WATER: (176, 208, 252)}


def synthetic_raster() -> tuple[MapRaster, np.ndarray]:
    """A 100×80 px map at 1 m/px: a road, a lake, a park and two buildings (one 12×10 m, one
    3×3 m, below the 16 m² object minimum)."""
    truth = np.full((80, 100), OTHER, np.uint8)
    truth[:, 40:48] = ROAD
    truth[50:80, 60:100] = WATER
    truth[0:30, 0:30] = VEGETATION
    truth[10:20, 60:72] = BUILDING
    truth[60:63, 10:13] = BUILDING
    image = np.zeros((80, 100, 3), np.uint8)
    for cls, colour in COLOUR.items():
        image[truth == cls] = colour
    return MapRaster(image, GeoTransform(500_000.0, 4_000_080.0, 1.0), "EPSG:32618"), truth


def test_cell_majority_counts_pixel_centres():
    classes = np.zeros((6, 6), np.uint8)
    classes[:3, :3] = WATER
    classes[3:, 3:] = ROAD
    classes[0, 3] = BUILDING
    assert cell_majority(classes, 1.0, 3.0).tolist() == [[WATER, OTHER], [OTHER, ROAD]]
    # 0.9 m pixels into 2 m cells: 5 px (4.5 m) hold two whole cells, the rest is dropped.
    assert cell_majority(np.full((5, 5), WATER, np.uint8), 0.9, 2.0).shape == (2, 2)
    with pytest.raises(ValueError, match="holds no 2 m cell"):
        cell_majority(np.zeros((2, 2), np.uint8), 0.9, 2.0)


def test_terrain_map_of_a_synthetic_raster():
    raster, truth = synthetic_raster()
    terrain = terrain_map_of(raster, cell_m=2.0)
    assert terrain.classes.shape == (40, 50)
    assert terrain.transform == GeoTransform(500_000.0, 4_000_080.0, 2.0)
    assert terrain.classes[30, 40] == WATER and terrain.classes[5, 5] == VEGETATION
    assert terrain.classes[20, 21] == ROAD and terrain.classes[7, 32] == BUILDING
    assert terrain.class_names == CLASSES and terrain.decoding_sha256 == decoding_sha256()
    # One object: the 120 m² building, centred at columns 60–71 (x 60–72 m), rows 10–19.
    assert terrain.objects.shape == (1, 2)
    np.testing.assert_allclose(terrain.objects[0], [500_066.0, 4_000_065.0])
    assert len(terrain_map_of(raster, 2.0, min_area_m2=4).objects) == 2
    assert len(terrain_map_of(raster, 2.0, max_area_m2=100).objects) == 0
    with pytest.raises(ValueError, match="cell size"):
        terrain_map_of(raster, cell_m=0)


def test_strip_decoding_matches_whole_image_decoding(monkeypatch):
    raster, _ = synthetic_raster()
    monkeypatch.setattr(tm, "DECODE_STRIP_ROWS", 16)
    assert np.array_equal(tm.decode_raster(raster.image), decode_map(raster.image))


def test_round_trip(tmp_path):
    raster, _ = synthetic_raster()
    terrain = terrain_map_of(raster)
    path = tmp_path / "a.tmap"
    write_terrain_map(terrain, path)
    assert path.stat().st_size == HEADER_BYTES + terrain.classes.size + 16 * len(terrain.objects)
    back = read_terrain_map(path)
    assert np.array_equal(back.classes, terrain.classes)
    np.testing.assert_array_equal(back.objects, terrain.objects)
    assert (back.transform, back.crs, back.class_names, back.object_class, back.decoding_sha256) == \
        (terrain.transform, "EPSG:32618", CLASSES, "building", decoding_sha256())
    raw = path.read_bytes()
    assert raw[:8] == b"AERLTMAP" and struct.unpack_from("<III", raw, 8) == (1, 1024, 50)
    assert raw[216:216 + 5] == b"other" and raw[216 + 32:216 + 32 + 8] == b"building"
    assert raw[568:1024] == bytes(456)
    empty = TerrainMap(np.zeros((3, 4), np.uint8), GeoTransform(0, 0, 2.0), "EPSG:3857",
                       ("bare",), np.zeros((0, 2)))
    write_terrain_map(empty, tmp_path / "empty.tmap")
    assert read_terrain_map(tmp_path / "empty.tmap").objects.shape == (0, 2)


def corrupt(path: Path, offset: int, data: bytes, fix_crc: bool = False) -> None:
    raw = bytearray(path.read_bytes())
    raw[offset:offset + len(data)] = data
    if fix_crc:
        raw[28:32] = struct.pack("<I", zlib.crc32(bytes(raw[HEADER_BYTES:])))
    path.write_bytes(bytes(raw))


@pytest.mark.parametrize("offset, data, fix_crc, message", [
    (0, b"AERLGRID", False, "bad magic"),
    (8, struct.pack("<I", 2), False, "version 2"),
    (12, struct.pack("<I", 512), False, "header size 512"),
    (24, struct.pack("<I", 9), False, "9 classes"),
    (24, struct.pack("<I", 0), False, "0 classes"),
    (40, struct.pack("<d", 0.5), False, "not north-up"),
    (32 + 8, struct.pack("<d", -2.0), False, "not north-up"),
    (16, struct.pack("<I", 51), False, "size .* the header says"),
    (80, struct.pack("<Q", 7), False, "size .* the header says"),
    (HEADER_BYTES + 3, b"\x01", False, "checksum mismatch"),
    (HEADER_BYTES + 3, b"\x05", True, "holds 5, only 5 classes"),
])
def test_invalid_files_are_refused_with_one_line_errors(tmp_path, offset, data, fix_crc, message):
    raster, _ = synthetic_raster()
    path = tmp_path / "bad.tmap"
    write_terrain_map(terrain_map_of(raster), path)
    corrupt(path, offset, data, fix_crc)
    with pytest.raises(TerrainMapError, match=message) as error:
        read_terrain_map(path)
    assert "\n" not in str(error.value)


def test_short_file_and_writer_checks(tmp_path):
    (tmp_path / "short.tmap").write_bytes(b"AERLTMAP")
    with pytest.raises(TerrainMapError, match="too short"):
        read_terrain_map(tmp_path / "short.tmap")
    bad = TerrainMap(np.full((2, 2), 3, np.uint8), GeoTransform(0, 0, 1.0), "EPSG:3857",
                     ("a", "b"), np.zeros((0, 2)))
    with pytest.raises(ValueError, match="holds 3, only 2 classes"):
        write_terrain_map(bad, tmp_path / "x.tmap")
    assert not (tmp_path / "x.tmap").exists()


def write_area(directory: Path, raster: MapRaster) -> None:
    directory.mkdir()
    Image.fromarray(raster.image).save(directory / "map.png")
    Image.fromarray(raster.image).save(directory / "aerial.png")
    t = raster.transform
    (directory / "area.yaml").write_text(yaml.safe_dump({
        "name": "t", "crs": raster.crs, "geotransform": [t.x0, t.gsd, 0.0, t.y0, 0.0, -t.gsd],
        "aerial": "aerial.png", "map": "map.png"}))


def test_cli_on_an_area_and_on_a_world_file_raster(tmp_path, capsys):
    raster, _ = synthetic_raster()
    write_area(tmp_path / "area", raster)
    assert main(["--area", str(tmp_path / "area"), "--out", str(tmp_path / "a.tmap")]) == 0
    assert "50×40 cells of 2 m, 1 building objects" in capsys.readouterr().out
    from_area = read_terrain_map(tmp_path / "a.tmap")

    Image.fromarray(raster.image).save(tmp_path / "map.png")
    t = raster.transform
    # World file: pixel size, rotations, −pixel size, centre of the top-left pixel.
    (tmp_path / "map.pgw").write_text(f"{t.gsd}\n0\n0\n{-t.gsd}\n{t.x0 + t.gsd / 2}\n{t.y0 - t.gsd / 2}\n")
    assert main(["--map", str(tmp_path / "map.png"), "--crs", "EPSG:32618", "--cell-m", "2",
                 "--out", str(tmp_path / "b.tmap")]) == 0
    from_map = read_terrain_map(tmp_path / "b.tmap")
    assert np.array_equal(from_map.classes, from_area.classes)
    np.testing.assert_allclose(from_map.objects, from_area.objects)
    assert from_map.transform == from_area.transform

    assert main(["--area", str(tmp_path / "nowhere"), "--out", str(tmp_path / "c.tmap")]) == 1
    assert main(["--area", str(tmp_path / "area"), "--cell-m", "-1", "--out", str(tmp_path / "c.tmap")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 2 and "no area description" in err and "cell size" in err
    assert not (tmp_path / "c.tmap").exists()


def test_demo_terrain_map_is_the_demo_area_decoded():
    shipped = read_terrain_map(DEMO / "terrain.tmap")
    area = load_area(DEMO)
    assert shipped.crs == area.crs and shipped.decoding_sha256 == decoding_sha256()
    assert shipped.transform == GeoTransform(area.transform.x0, area.transform.y0, 2.0)
    assert shipped.classes.shape == (810, 810)
    fresh = terrain_map_of(MapRaster(area.map, area.transform, area.crs))
    assert np.array_equal(fresh.classes, shipped.classes)
    np.testing.assert_allclose(fresh.objects, shipped.objects)
    assert (DEMO / "terrain.tmap").stat().st_size <= 1_000_000
