"""train.sim.distractors: a large map around a flight area, and the 1,000 km² map it wrote."""
from pathlib import Path

import pytest
import yaml

from train.core.config import REPO_ROOT
from train.sim.area import TILE_PX, check_spec, parse_tile
from train.sim.distractors import main, surround

LARGE = REPO_ROOT / "python" / "train" / "configs" / "areas" / "large"
SMALL = {"name": "small", "tiles": ["val/1.jpg", "val/2.jpg", "val/3.jpg", "val/4.jpg"], "columns": 2,
         "crs": "EPSG:32618", "origin": [1000.0, 9000.0], "gsd": 0.9}


def test_the_flight_area_keeps_its_ground_inside_the_larger_map():
    large = surround(SMALL, "big", columns=5, rows=4, at=(2, 1), seed=3, available=30, exclude=["val/9.jpg"])
    check_spec(large)
    tile_m = TILE_PX * 0.9
    assert large["origin"] == [1000.0 - 2 * tile_m, 9000.0 + 1 * tile_m]
    assert (large["crs"], large["gsd"], large["columns"], len(large["tiles"])) == ("EPSG:32618", 0.9, 5, 20)
    grid = [large["tiles"][r * 5:(r + 1) * 5] for r in range(4)]
    assert [grid[1][2:4], grid[2][2:4]] == [["val/1.jpg", "val/2.jpg"], ["val/3.jpg", "val/4.jpg"]]
    distractors = [tile for tile in large["tiles"] if tile not in SMALL["tiles"]]
    assert len(distractors) == 16
    for tile in distractors:
        name, reflection = parse_tile(tile)
        assert name.startswith("val/") and name != "val/9.jpg"
        assert reflection is not None or name not in SMALL["tiles"]  # a flight tile comes back mirrored only
    # Seeded: the same call gives the same map, another seed another one.
    assert surround(SMALL, "big", 5, 4, (2, 1), 3, 30, ["val/9.jpg"]) == large
    assert surround(SMALL, "big", 5, 4, (2, 1), 4, 30, ["val/9.jpg"])["tiles"] != large["tiles"]


@pytest.mark.parametrize("arguments, words", [
    ({"columns": 3, "rows": 4, "at": (2, 1)}, "does not fit"),
    ({"columns": 5, "rows": 4, "at": (-1, 0)}, "does not fit"),
    ({"columns": 40, "rows": 40, "at": (0, 0)}, "distractor tiles needed"),
])
def test_impossible_layouts_are_refused(arguments, words):
    with pytest.raises(ValueError, match=words):
        surround(SMALL, "big", seed=3, available=30, exclude=[], **arguments)


def test_the_1000_km2_map_is_val_large_among_mirrored_val_distractors_as_recorded(tmp_path):
    # Issue 18 item 5: ≥ 1,000 km², map-only distractors from val tiles that are not real
    # neighbours; the spec is what its recorded command writes.
    spec = yaml.safe_load((LARGE / "val_1000.yaml").read_text())
    flight = yaml.safe_load((LARGE / "val_large.yaml").read_text())
    check_spec(spec)
    rows = len(spec["tiles"]) // spec["columns"]
    assert spec["columns"] * rows * (TILE_PX * spec["gsd"] / 1000) ** 2 >= 1000
    assert all(parse_tile(tile)[0].startswith("val/") for tile in spec["tiles"])
    demo = set(yaml.safe_load((REPO_ROOT / "demo" / "spec.yaml").read_text())["tiles"])
    assert not demo & {parse_tile(tile)[0] for tile in spec["tiles"]}
    identity = [tile for tile in spec["tiles"] if parse_tile(tile)[1] is None]
    assert sorted(identity) == sorted(set(identity)) and set(flight["tiles"]) <= set(identity)
    command = (LARGE / "val_1000.yaml").read_text().splitlines()[3].lstrip("# ").split()[3:]
    out = tmp_path / "again.yaml"
    argv = [*command[:command.index("--out") + 1], str(out)]
    assert main(argv) == 0
    assert yaml.safe_load(out.read_text()) == spec
