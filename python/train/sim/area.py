"""Test areas: patchworks of tiles laid out on a grid, aerial and map halves alike.

The pix2pix tiles carry no coordinates and are not adjacent, so an area is a declared
mosaic: a list of tiles, a number of columns and a declared georeference (CRS and origin).
`python -m train.area --spec SPEC.yaml --out DIR` writes DIR/aerial.jpg, DIR/map.jpg and
DIR/area.yaml; :func:`load_area` reads them back for the grid tool and the simulator.
"""
from __future__ import annotations

import argparse
import sys
import warnings
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import yaml
from PIL import Image

from ..core.atomic import atomic_path, write_text
from ..core.config import data_root
from ..core.geometry import GeoTransform
from ..core.raster import raster_tensor

TILE_PX = 600  # each pix2pix file is two 600×600 halves: aerial | map
# The largest mosaic load_area reads. PIL refuses images over 179 Mpx as possible decompression
# bombs; an area's mosaics are our own (write_area), and issue 18's 1,000 km² map is 1.25 Gpx at
# 0.9 m/px. 1.6e9 px (~1,300 km², 4.8 GB per RGB mosaic) still refuses a header that lies.
AREA_MAX_PIXELS = 1_600_000_000
# A tile may be laid mirrored ("val/12.jpg:flip_lr"), both halves alike: a distractor that is no
# real neighbour of anything (train.sim.distractors). Reflections only: a rotated copy would be
# the same ground at another yaw, which the grid's orientations would match exactly.
REFLECTIONS = {
    "flip_lr": lambda a: a[:, ::-1],
    "flip_ud": lambda a: a[::-1],
    "transpose": lambda a: a.transpose(1, 0, 2),
    "transverse": lambda a: a[::-1, ::-1].transpose(1, 0, 2),  # the mirror about the other diagonal
}


def parse_tile(entry: str) -> tuple[str, str | None]:
    """'val/12.jpg' → ('val/12.jpg', None); 'val/12.jpg:transpose' → ('val/12.jpg', 'transpose')."""
    name, _, reflection = str(entry).partition(":")
    if reflection and reflection not in REFLECTIONS:
        raise ValueError(f"tile {entry}: unknown reflection {reflection!r} (one of {', '.join(REFLECTIONS)})")
    return name, reflection or None


@dataclass
class Area:
    """A north-up aerial mosaic and the map mosaic of the same ground."""

    aerial: np.ndarray  # H×W×3 uint8
    map: np.ndarray  # H×W×3 uint8
    transform: GeoTransform
    crs: str

    @property
    def size_m(self) -> tuple[float, float]:
        return self.transform.extent_m(self.aerial.shape)

    def raster(self, which: str, factor: int = 1) -> tuple[torch.Tensor, GeoTransform]:
        """One mosaic ('aerial' or 'map') as a float C×H×W tensor of 0–255 values, box-downsampled by ``factor``."""
        return raster_tensor(getattr(self, which), self.transform, factor)


def build_mosaics(tiles: list[str], columns: int, root: Path) -> tuple[np.ndarray, np.ndarray]:
    """Lay out ``tiles`` (paths relative to the data root, e.g. 'val/1.jpg') row by row."""
    rows = -(-len(tiles) // columns)
    aerial = np.zeros((rows * TILE_PX, columns * TILE_PX, 3), np.uint8)
    cartographic = np.zeros_like(aerial)
    for index, entry in enumerate(tiles):
        name, reflection = parse_tile(entry)
        path = root / name
        if not path.is_file():
            raise FileNotFoundError(f"tile not found: {path}")
        pair = np.asarray(Image.open(path).convert("RGB"))
        if pair.shape != (TILE_PX, 2 * TILE_PX, 3):
            raise ValueError(f"tile {path} is {pair.shape[1]}×{pair.shape[0]}, expected 1200×600")
        mirror = REFLECTIONS[reflection] if reflection else (lambda a: a)
        row, col = divmod(index, columns)
        window = np.s_[row * TILE_PX:(row + 1) * TILE_PX, col * TILE_PX:(col + 1) * TILE_PX]
        aerial[window] = mirror(pair[:, :TILE_PX])
        cartographic[window] = mirror(pair[:, TILE_PX:])
    return aerial, cartographic


def pick_tiles(split: str, available: int, seed: int, exclude: list[str], start: int, count: int) -> list[str]:
    """Tiles ``start … start+count`` of a seeded shuffle of ``split``/1…available.jpg minus ``exclude``:
    how the evaluation areas' tile lists were drawn (their specs record the arguments), so that
    areas drawn from the same shuffle at disjoint positions share no tile."""
    pool = [f"{split}/{index}.jpg" for index in range(1, available + 1) if f"{split}/{index}.jpg" not in set(exclude)]
    order = np.random.default_rng(seed).permutation(len(pool))
    if start < 0 or start + count > len(pool):
        raise ValueError(f"tiles {start}…{start + count} requested from a pool of {len(pool)}")
    return [pool[i] for i in order[start:start + count]]


REQUIRED_KEYS = ("name", "tiles", "columns", "crs", "origin", "gsd")


def check_spec(spec) -> None:
    """One-line errors for a malformed area spec."""
    if not isinstance(spec, dict):
        raise ValueError("area spec is not a YAML mapping")
    missing = [key for key in REQUIRED_KEYS if key not in spec]
    if missing:
        raise ValueError(f"area spec lacks {', '.join(missing)}")
    tiles, columns = spec["tiles"], spec["columns"]
    if not isinstance(tiles, list) or not tiles:
        raise ValueError("area spec: tiles must be a non-empty list")
    if not isinstance(columns, int) or columns < 1:
        raise ValueError(f"area spec: columns must be a positive integer, not {columns!r}")
    if len(tiles) % columns:
        raise ValueError(f"area spec: {len(tiles)} tiles do not fill rows of {columns} columns")
    counts = Counter(tiles)
    repeated = sorted(tile for tile, count in counts.items() if count > 1)
    if repeated:
        raise ValueError(f"area spec: tiles repeated: {', '.join(repeated[:5])}")
    for tile in tiles:
        parse_tile(tile)
    if not (isinstance(spec["origin"], list) and len(spec["origin"]) == 2) or not spec["gsd"] > 0:
        raise ValueError("area spec: origin must be [x0, y0] and gsd > 0")


def write_area(spec: dict, out: Path, root: Path) -> None:
    check_spec(spec)
    aerial, cartographic = build_mosaics(spec["tiles"], spec["columns"], root)
    out.mkdir(parents=True, exist_ok=True)
    description = {
        "name": spec["name"],
        "crs": spec["crs"],
        # GDAL order, pixel corners: (x0, gsd, 0, y0, 0, -gsd)
        "geotransform": [spec["origin"][0], spec["gsd"], 0.0, spec["origin"][1], 0.0, -spec["gsd"]],
        "aerial": "aerial.jpg",
        "map": "map.jpg",
        "source": {"tiles": spec["tiles"], "columns": spec["columns"]},
    }
    # Atomic writes: a tool interrupted half way leaves the previous files intact.
    # The source tiles are JPEG already; the map is re-encoded at a higher quality because its
    # flat colours show compression artefacts sooner.
    for name, image, quality in (("aerial.jpg", aerial, spec.get("aerial_quality", 85)),
                                 ("map.jpg", cartographic, spec.get("map_quality", 90))):
        with atomic_path(out / name) as tmp:
            Image.fromarray(image).save(tmp, format="JPEG", quality=quality)
    write_text(out / "area.yaml", yaml.safe_dump(description, sort_keys=False))


def _read_mosaic(path: Path) -> np.ndarray:
    """An RGB mosaic of at most AREA_MAX_PIXELS, PIL's own bound lifted for this read only."""
    default = Image.MAX_IMAGE_PIXELS
    Image.MAX_IMAGE_PIXELS = AREA_MAX_PIXELS  # PIL warns beyond it and refuses beyond twice it
    try:
        with warnings.catch_warnings():  # the bound is checked below, with a message of ours
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            image = Image.open(path)
        with image:
            if image.width * image.height > AREA_MAX_PIXELS:
                raise ValueError(f"{path}: {image.width}×{image.height} px is more than an area's "
                                 f"{AREA_MAX_PIXELS / 1e6:.0f} Mpx")
            # No convert() of an RGB mosaic: it would copy an image that may be gigabytes.
            return np.asarray(image if image.mode == "RGB" else image.convert("RGB"))
    except Image.DecompressionBombError as error:
        raise ValueError(f"{path}: more than an area's {AREA_MAX_PIXELS / 1e6:.0f} Mpx ({error})") from None
    finally:
        Image.MAX_IMAGE_PIXELS = default


def _read_description(directory: Path) -> tuple[dict, GeoTransform]:
    description_path = directory / "area.yaml"
    if not description_path.is_file():
        raise FileNotFoundError(f"no area description: {description_path}")
    description = yaml.safe_load(description_path.read_text())
    gt = description["geotransform"]
    if gt[2] != 0 or gt[4] != 0 or gt[1] != -gt[5]:
        raise ValueError(f"{description_path}: only north-up square-pixel areas are supported")
    return description, GeoTransform(gt[0], gt[3], gt[1])


def load_area(directory: Path | str) -> Area:
    directory = Path(directory)
    description, transform = _read_description(directory)
    aerial, cartographic = (_read_mosaic(directory / description[which]) for which in ("aerial", "map"))
    if aerial.shape != cartographic.shape:
        raise ValueError(f"{directory}: aerial {aerial.shape} and map {cartographic.shape} differ in size")
    return Area(aerial, cartographic, transform, description["crs"])


def load_area_map(directory: Path | str) -> tuple[np.ndarray, GeoTransform, str]:
    """The map mosaic alone, its transform and CRS: what the grid tool needs, without the aerial
    mosaic's memory (3.8 GB of it for the 1,000 km² map)."""
    directory = Path(directory)
    description, transform = _read_description(directory)
    return _read_mosaic(directory / description["map"]), transform, description["crs"]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spec", required=True, type=Path,
                        help="YAML: name, tiles (relative to the data root), columns, crs, origin [x0, y0], gsd")
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--data-root", type=Path, default=None, help="default: $AERLOC_DATA or ../shared/data/pix2pix-maps")
    args = parser.parse_args(argv)
    try:
        spec = yaml.safe_load(args.spec.read_text())
        write_area(spec, args.out, args.data_root or data_root())
    except (OSError, ValueError, KeyError, yaml.YAMLError) as error:
        print(f"train.area: {error}", file=sys.stderr)
        return 1
    return 0
