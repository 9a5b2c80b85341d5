"""Terrain classes decoded from the Google-style map half of the tiles (issue 7; docs/terrain.md).

The map renders every kind of ground in a few flat colours, so the class of a map pixel is the
class of the nearest reference colour of :data:`REFERENCE_COLOURS`. JPEG artefacts, anti-aliased
edges, building outlines and text labels fall between or far from those colours, so decoding is
robust in two steps: a pixel farther than :data:`DISTANCE_CUT` from every reference is unknown,
and every class map is then smoothed by a majority vote over a :data:`VOTE_PX` square window of
known pixels (unknown pixels with no known pixel in their window take the nearest known pixel's
class). The decoded classes are the training labels of the terrain classifier (train.terrain),
the map side of the terrain measurement models (train.terrain_map) and, as connected components
of the building class, the map's objects (:func:`building_instances`).

    python -m train.map_classes --figure ../docs/terrain_decoding.png   (class frequencies, figure)
"""
from __future__ import annotations

import argparse
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image
from scipy import ndimage

from ..core.atomic import atomic_path
from ..core.config import data_root
from ..embedding.data import decode_tile, tile_paths

CLASSES = ("other", "building", "road", "vegetation", "water")
OTHER, BUILDING, ROAD, VEGETATION, WATER = range(len(CLASSES))
UNKNOWN = 255

# (what the map shows, RGB, class). Colours are the modes of flat (5×5 variance < 6) map pixels
# over every 7th train tile, quantised to 4 (docs/terrain.md shows how each was checked).
REFERENCE_COLOURS: tuple[tuple[str, tuple[int, int, int], int], ...] = (
    ("background land", (232, 228, 220), OTHER),
    ("commercial / institutional area (tan)", (232, 221, 189), OTHER),
    ("campus / park-like area (light tan)", (236, 224, 208), OTHER),
    ("airport grounds (grey)", (220, 216, 212), OTHER),
    # Runways are paved, but their colour lies between park green and grey land, where
    # JPEG-blurred park edges fall: as "road" they put roads along every park edge.
    ("runway / taxiway", (208, 200, 188), OTHER),
    ("hospital area (pink)", (236, 208, 204), OTHER),
    ("building", (244, 241, 236), BUILDING),
    ("building (large / dense blocks)", (240, 240, 232), BUILDING),
    ("street", (252, 252, 252), ROAD),
    ("highway (orange)", (250, 156, 36), ROAD),
    ("highway edge / ramp (orange-yellow)", (252, 192, 68), ROAD),
    ("arterial road (yellow)", (252, 224, 152), ROAD),
    ("arterial road (dark yellow)", (252, 224, 102), ROAD),
    ("park", (200, 220, 172), VEGETATION),
    ("park (saturated)", (192, 216, 156), VEGETATION),
    ("cemetery / golf course", (184, 208, 184), VEGETATION),
    ("water", (176, 208, 252), WATER),
)
DISTANCE_CUT = 30.0  # RGB Euclidean distance beyond which a pixel is unknown (text, arrows)
VOTE_PX = 3           # side of the majority-vote window (odd)

_COLOURS = np.array([colour for _, colour, _ in REFERENCE_COLOURS], np.float32)
_CLASS_OF = np.array([cls for _, _, cls in REFERENCE_COLOURS], np.uint8)


def decoding_sha256() -> str:
    """SHA-256 (hex) of everything that decides a pixel's class: the class names, the reference
    table, the distance cut and the vote window. Stored in the terrain model
    (``aerloc.decoding_sha256``) and in every .tmap header, so a consumer can tell whether the
    two sides were decoded alike."""
    table = {"classes": list(CLASSES),
             "references": [[list(colour), CLASSES[cls]] for _, colour, cls in REFERENCE_COLOURS],
             "distance_cut": DISTANCE_CUT, "vote_px": VOTE_PX}
    return hashlib.sha256(json.dumps(table, sort_keys=True).encode()).hexdigest()


def nearest_reference(image: np.ndarray) -> np.ndarray:
    """H×W uint8: the class of each pixel's nearest reference colour, UNKNOWN beyond the cut.
    A map has few distinct colours (tens of thousands per tile), so distances are computed
    once per distinct colour."""
    if image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"map image must be H×W×3 RGB, got shape {image.shape}")
    pixels = image.astype(np.int32)
    keys = (pixels[..., 0] << 16) | (pixels[..., 1] << 8) | pixels[..., 2]
    colours, inverse = np.unique(keys, return_inverse=True)
    rgb = np.stack([colours >> 16, (colours >> 8) & 255, colours & 255], -1).astype(np.float32)
    distance = np.linalg.norm(rgb[:, None, :] - _COLOURS, axis=-1)
    nearest = distance.argmin(-1)
    classes = _CLASS_OF[nearest]
    classes[distance[np.arange(len(colours)), nearest] > DISTANCE_CUT] = UNKNOWN
    return classes[inverse.reshape(keys.shape)]


def majority_vote(labels: np.ndarray, window: int = VOTE_PX) -> np.ndarray:
    """Per pixel, the most frequent known class in its ``window``² neighbourhood (ties: lower
    class index); where the window holds no known pixel, the class of the nearest known pixel."""
    votes = np.stack([ndimage.uniform_filter((labels == k).astype(np.float32), window,
                                             mode="nearest") for k in range(len(CLASSES))])
    voted = votes.argmax(0).astype(np.uint8)
    empty = votes.max(0) <= 0
    if empty.any():
        known = labels != UNKNOWN
        if not known.any():
            raise ValueError("no map pixel is near any reference colour: is this a map image?")
        _, (rows, cols) = ndimage.distance_transform_edt(~known, return_indices=True)
        voted[empty] = labels[rows[empty], cols[empty]]
    return voted


def decode_map(image: np.ndarray) -> np.ndarray:
    """H×W uint8 class index (into :data:`CLASSES`) of every pixel of an H×W×3 RGB map image."""
    return majority_vote(nearest_reference(image))


@dataclass(frozen=True)
class Instance:
    """One building footprint of a decoded map, in pixel-corner coordinates (docs/conventions.md):
    pixel (col, row) covers [col, col+1) × [row, row+1)."""

    box: tuple[int, int, int, int]     # (x0, y0, x1, y1): columns x0…x1-1, rows y0…y1-1
    centroid: tuple[float, float]      # (x, y): mean of the pixel centres
    area_px: int


def building_instances(classes: np.ndarray, min_area_px: float = 20,
                       max_area_px: float = float("inf")) -> list[Instance]:
    """The map's objects: 4-connected components of the building class with ``min_area_px``
    to ``max_area_px`` pixels. 4-connectivity keeps row houses that touch only at a corner
    apart; the darker outline the map draws between adjoining buildings decodes as
    non-building, so it separates them too."""
    components, count = ndimage.label(classes == BUILDING)
    if count == 0:
        return []
    index = np.arange(1, count + 1)
    areas = ndimage.sum_labels(np.ones_like(components), components, index)
    centres = ndimage.center_of_mass(np.ones_like(components), components, index)
    instances = []
    for slices, area, (row, col) in zip(ndimage.find_objects(components), areas, centres):
        if min_area_px <= area <= max_area_px:
            rows, cols = slices
            instances.append(Instance((cols.start, rows.start, cols.stop, rows.stop),
                                      (float(col) + 0.5, float(row) + 0.5), int(area)))
    return instances


def class_frequencies(classes: np.ndarray) -> np.ndarray:
    """Share of each class among the pixels of ``classes``."""
    return np.bincount(classes.ravel(), minlength=len(CLASSES))[:len(CLASSES)] / classes.size


# Display colours of the classes in figures (not the decoding colours).
CLASS_DISPLAY = np.array([[200, 190, 170], [220, 60, 60], [60, 60, 60], [60, 170, 60],
                          [50, 110, 230]], np.uint8)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="class frequencies of the decoded map halves "
                                                 "and a figure of map vs decoded classes")
    parser.add_argument("--every", type=int, default=10, help="use every k-th tile of each split")
    parser.add_argument("--figure", type=Path, help="PNG: map | decoded classes | aerial")
    parser.add_argument("--figure-tiles", nargs="*",
                        default=["train/21", "train/345", "train/221"],
                        help="tiles whose top-left 300×300 pixels the figure shows")
    args = parser.parse_args(argv)
    root = data_root()
    print(f"decoding table sha256 {decoding_sha256()}")
    for split in ("train", "val"):
        paths = tile_paths(root, split)[::args.every]
        counts, buildings = np.zeros(len(CLASSES)), 0
        for path in paths:
            classes = decode_map(decode_tile(path, 1)[3:].transpose(1, 2, 0))
            counts += np.bincount(classes.ravel(), minlength=len(CLASSES))
            buildings += len(building_instances(classes))
        shares = " ".join(f"{name} {100 * share:.1f}%"
                          for name, share in zip(CLASSES, counts / counts.sum()))
        print(f"{split} ({len(paths)} tiles): {shares}; {buildings / len(paths):.1f} buildings "
              "per tile")
    if args.figure:
        rows = []
        for name in args.figure_tiles:
            tile = decode_tile(root / f"{name}.jpg", 1)[:, :300, :300]
            aerial, cartographic = tile[:3].transpose(1, 2, 0), tile[3:].transpose(1, 2, 0)
            rows.append(np.concatenate([cartographic, CLASS_DISPLAY[decode_map(cartographic)],
                                        aerial], axis=1))
        # A 96-colour palette keeps the figure small (the map and class columns are flat).
        figure = Image.fromarray(np.concatenate(rows)).quantize(96)
        with atomic_path(args.figure) as tmp:
            figure.save(tmp, optimize=True)
        print(f"figure → {args.figure}")
