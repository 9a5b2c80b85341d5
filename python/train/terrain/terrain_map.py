"""The terrain map file (``.tmap``, docs/terrain_map_format.md): the map side of the second
paper's measurement models, the area's map decoded into terrain classes on a regular cell
raster plus the map's objects (building footprint centroids).

    python -m train.terrain_map --area demo --out demo/terrain.tmap [--cell-m 2.0]
    python -m train.terrain_map --map city.tif --out city.tmap
    python -m train.terrain_map --map city.png --crs EPSG:32633 --out city.tmap   # world file

The map raster is decoded at its native resolution (train.map_classes); each cell takes the
majority class of the native pixels whose centres fall inside it (ties: the lower class index).
The raster covers the whole cells that fit in the map (a partial last column or row is
dropped). Objects are the building instances of the native class raster with an area in
[--min-area-m2, --max-area-m2], the detector's object definition (train.detector), at their
footprint centroid in map-frame metres.
"""
from __future__ import annotations

import argparse
import math
import struct
import sys
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.atomic import atomic_path
from ..core.geometry import GeoTransform
from ..core.raster import MapRaster
from ..grid.build import load_raster
from .classes import BUILDING, CLASSES, building_instances, decode_map, decoding_sha256

MAGIC = b"AERLTMAP"
VERSION = 1
HEADER_BYTES = 1024
MAX_CLASSES = 8
# magic, version, header_bytes, W, H, C, crc32, geotransform[6], N, crs, class names[8],
# object class, decoding sha256; then reserved zeros up to HEADER_BYTES.
_HEADER = struct.Struct("<8sIIIIII6dQ128s" + "32s" * MAX_CLASSES + "32s64s")
OBJECT_DTYPE = np.dtype("<f8")
DEFAULT_CELL_M = 2.0
# The detector's object definition (train.detection.task.DEFAULTS["detector"]): components smaller
# than 16 m² are specks, larger than 2000 m² mostly merged blocks.
DEFAULT_MIN_AREA_M2 = 16.0
DEFAULT_MAX_AREA_M2 = 2000.0
DECODE_STRIP_ROWS = 2048  # map rows decoded at once (bounded memory on large maps)
VOTE_MARGIN_ROWS = 8      # overlap so the majority vote sees across strip seams


class TerrainMapError(ValueError):
    """The file is not a valid terrain map."""


@dataclass
class TerrainMap:
    classes: np.ndarray          # H × W uint8, class index of cell [row][col]
    transform: GeoTransform      # pixel-corner, north-up: the cell size is transform.gsd
    crs: str
    class_names: tuple[str, ...]
    objects: np.ndarray          # N × 2 float64 map-frame (x, y) of the object centres
    object_class: str = "building"
    decoding_sha256: str = ""

    @property
    def cell_m(self) -> float:
        return self.transform.gsd


def decode_raster(image: np.ndarray) -> np.ndarray:
    """H×W class indices of an H×W×3 map image, decoded in overlapping row strips."""
    height = image.shape[0]
    out = np.empty(image.shape[:2], np.uint8)
    for top in range(0, height, DECODE_STRIP_ROWS):
        lo, hi = max(0, top - VOTE_MARGIN_ROWS), min(height, top + DECODE_STRIP_ROWS + VOTE_MARGIN_ROWS)
        strip = decode_map(image[lo:hi])
        out[top:top + DECODE_STRIP_ROWS] = strip[top - lo:top - lo + DECODE_STRIP_ROWS]
    return out


def cell_majority(classes: np.ndarray, gsd: float, cell_m: float) -> np.ndarray:
    """(H', W') majority class per cell of side ``cell_m`` over the native pixels (side ``gsd``)
    whose centres fall in it; H' = ⌊H·gsd / cell_m⌋ and likewise W'."""
    height, width = classes.shape
    rows, cols = math.floor(height * gsd / cell_m + 1e-9), math.floor(width * gsd / cell_m + 1e-9)
    if rows < 1 or cols < 1:
        raise ValueError(f"a {width}×{height} px map at {gsd:g} m/px holds no {cell_m:g} m cell")
    row_of = np.floor((np.arange(height) + 0.5) * gsd / cell_m).astype(np.int64)
    col_of = np.floor((np.arange(width) + 0.5) * gsd / cell_m).astype(np.int64)
    inside = col_of < cols
    count = len(CLASSES)
    out = np.empty((rows, cols), np.uint8)
    for row in range(rows):   # one cell row at a time: bounded memory on large maps
        block = classes[row_of == row][:, inside]
        votes = np.bincount((col_of[inside] * count + block).ravel(), minlength=cols * count)
        out[row] = votes.reshape(cols, count).argmax(-1)
    return out


def terrain_map_of(raster: MapRaster, cell_m: float = DEFAULT_CELL_M,
                   min_area_m2: float = DEFAULT_MIN_AREA_M2,
                   max_area_m2: float = DEFAULT_MAX_AREA_M2) -> TerrainMap:
    """Decode a map raster into its terrain map (cells of ``cell_m``) and objects."""
    if not cell_m > 0:
        raise ValueError(f"cell size must be > 0 m, got {cell_m:g}")
    if not 0 <= min_area_m2 <= max_area_m2:
        raise ValueError(f"object areas need 0 ≤ min ≤ max, got [{min_area_m2:g}, {max_area_m2:g}] m²")
    gsd = raster.transform.gsd
    native = decode_raster(raster.image)
    cells = cell_majority(native, gsd, cell_m)
    pixel_area = gsd * gsd
    instances = building_instances(native, min_area_m2 / pixel_area, max_area_m2 / pixel_area)
    objects = np.array([raster.transform.pixel_to_world(*i.centroid) for i in instances],
                       np.float64).reshape(-1, 2)
    transform = GeoTransform(raster.transform.x0, raster.transform.y0, cell_m)
    return TerrainMap(cells, transform, raster.crs, CLASSES, objects, CLASSES[BUILDING],
                      decoding_sha256())


def _text(value: str, size: int, what: str) -> bytes:
    data = value.encode()
    if len(data) > size:
        raise ValueError(f"{what} {value!r} is longer than {size} bytes")
    return data


def write_terrain_map(terrain: TerrainMap, path: Path | str) -> None:
    """Write ``terrain`` to ``path`` atomically (docs/terrain_map_format.md)."""
    classes = np.ascontiguousarray(terrain.classes, np.uint8)
    height, width = classes.shape
    count = len(terrain.class_names)
    if not 1 <= count <= MAX_CLASSES:
        raise ValueError(f"{count} classes: the format holds 1–{MAX_CLASSES}")
    if classes.size and classes.max() >= count:
        raise ValueError(f"class raster holds {classes.max()}, only {count} classes")
    objects = np.ascontiguousarray(terrain.objects, OBJECT_DTYPE).reshape(-1, 2)
    body = classes.tobytes() + objects.tobytes()
    t = terrain.transform
    names = [_text(name, 32, "class name") for name in terrain.class_names]
    names += [b""] * (MAX_CLASSES - count)
    header = _HEADER.pack(MAGIC, VERSION, HEADER_BYTES, width, height, count, zlib.crc32(body),
                          t.x0, t.gsd, 0.0, t.y0, 0.0, -t.gsd, len(objects),
                          _text(terrain.crs, 128, "CRS"), *names,
                          _text(terrain.object_class, 32, "object class"),
                          _text(terrain.decoding_sha256, 64, "decoding sha256"))
    with atomic_path(path) as tmp:
        tmp.write_bytes(header.ljust(HEADER_BYTES, b"\0") + body)


def _string(raw: bytes) -> str:
    return raw.split(b"\0", 1)[0].decode()


def read_terrain_map(path: Path | str) -> TerrainMap:
    """Read and validate a .tmap; a :class:`TerrainMapError` names what is wrong."""
    path = Path(path)
    raw = path.read_bytes()
    if len(raw) < HEADER_BYTES:
        raise TerrainMapError(f"{path}: file too short for a terrain map header ({len(raw)} bytes)")
    (magic, version, header_bytes, width, height, count, crc, *rest) = _HEADER.unpack_from(raw)
    gt, (n_objects, crs), rest = rest[:6], rest[6:8], rest[8:]
    names, object_class, sha = rest[:MAX_CLASSES], rest[MAX_CLASSES], rest[MAX_CLASSES + 1]
    if magic != MAGIC:
        raise TerrainMapError(f"{path}: not a terrain map (bad magic {magic!r})")
    if version != VERSION:
        raise TerrainMapError(f"{path}: unsupported terrain map version {version}")
    if header_bytes != HEADER_BYTES:
        raise TerrainMapError(f"{path}: header size {header_bytes}, expected {HEADER_BYTES}")
    if not 1 <= count <= MAX_CLASSES:
        raise TerrainMapError(f"{path}: {count} classes, the format holds 1–{MAX_CLASSES}")
    if width < 1 or height < 1:
        raise TerrainMapError(f"{path}: empty class raster {width}×{height}")
    if gt[2] != 0 or gt[4] != 0 or not gt[1] > 0 or gt[1] != -gt[5] or not all(map(math.isfinite, gt)):
        raise TerrainMapError(f"{path}: geotransform {tuple(gt)} is not north-up with square cells")
    expected = HEADER_BYTES + width * height + n_objects * 16
    if len(raw) != expected:
        raise TerrainMapError(f"{path}: size {len(raw)} bytes, the header says {expected}")
    body = memoryview(raw)[HEADER_BYTES:]
    if zlib.crc32(body) != crc:
        raise TerrainMapError(f"{path}: checksum mismatch, the data is corrupt")
    classes = np.frombuffer(raw, np.uint8, width * height, HEADER_BYTES).reshape(height, width)
    if classes.max() >= count:
        raise TerrainMapError(f"{path}: class raster holds {classes.max()}, only {count} classes")
    objects = np.frombuffer(raw, OBJECT_DTYPE, n_objects * 2, HEADER_BYTES + width * height)
    return TerrainMap(classes.copy(), GeoTransform(gt[0], gt[3], gt[1]), _string(crs),
                      tuple(_string(name) for name in names[:count]),
                      objects.reshape(-1, 2).copy(), _string(object_class), _string(sha))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--area", type=Path, help="area directory (area.yaml and its map mosaic, train.area)")
    source.add_argument("--map", type=Path, help="georeferenced map raster: GeoTIFF, or an image with a world file")
    parser.add_argument("--crs", help="CRS of --map when the file does not record it, e.g. EPSG:32618")
    parser.add_argument("--cell-m", type=float, default=DEFAULT_CELL_M, help="cell side in metres")
    parser.add_argument("--min-area-m2", type=float, default=DEFAULT_MIN_AREA_M2,
                        help="smallest building footprint counted as an object")
    parser.add_argument("--max-area-m2", type=float, default=DEFAULT_MAX_AREA_M2,
                        help="largest building footprint counted as an object")
    parser.add_argument("--out", required=True, type=Path)
    args = parser.parse_args(argv)
    try:
        terrain = terrain_map_of(load_raster(args), args.cell_m, args.min_area_m2, args.max_area_m2)
        write_terrain_map(terrain, args.out)
    except (OSError, ValueError) as error:
        print(f"train.terrain_map: {error}", file=sys.stderr)
        return 1
    shares = np.bincount(terrain.classes.ravel(), minlength=len(CLASSES)) / terrain.classes.size
    print(f"train.terrain_map: {args.out}: {terrain.classes.shape[1]}×{terrain.classes.shape[0]} "
          f"cells of {args.cell_m:g} m, {len(terrain.objects)} {terrain.object_class} objects, "
          f"{args.out.stat().st_size / 1e6:.2f} MB; "
          + " ".join(f"{name} {100 * share:.1f}%" for name, share in zip(CLASSES, shares)))
    return 0
