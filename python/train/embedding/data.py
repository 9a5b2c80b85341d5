"""pix2pix maps tiles and the training batch sampler of paper §IV.B.

Each 1200×600 JPEG holds an aerial photo (left) and the pixel-aligned map (right). Tiles are
decoded once, reduced by ``downsample`` and cached as one uint8 array (T, 6, H, W): channels
0–2 aerial RGB, 3–5 map RGB. Rendering the six channels together through
:func:`train.core.geometry.render_views` guarantees that the aerial view and the map view of a
sample come from the same pose.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from PIL import Image

from ..core.atomic import atomic_path
from ..core.config import cache_dir, data_root
from ..core.geometry import GeoTransform, render_views
from . import camera_residual, photometric

# Tiles are separate islands: tile t gets its own frame, offset by t × this easting, so a
# (x, y) position identifies the tile it lies on.
TILE_SPACING_M = 10_000.0


def tile_paths(root: Path, split: str) -> list[Path]:
    paths = sorted((root / split).glob("*.jpg"), key=lambda p: int(p.stem))
    if not paths:
        raise FileNotFoundError(f"no tiles in {root / split}")
    return paths


def decode_tile(path: Path, factor: int) -> np.ndarray:
    """(6, H, W) uint8: aerial RGB then map RGB, box-filtered by ``factor``."""
    image = Image.open(path).convert("RGB")
    if factor > 1:
        image = image.reduce(factor)
    pixels = np.asarray(image)
    half = pixels.shape[1] // 2
    return np.concatenate([pixels[:, :half], pixels[:, half:]], axis=2).transpose(2, 0, 1)


def load_tiles(split: str, factor: int, root: Path | None = None, cache: Path | None = None,
               limit: int | None = None) -> np.ndarray:
    """All tiles of ``split`` as a (T, 6, H, W) uint8 array, memory-mapped from the cache
    (REPO_ROOT/build/cache/<split>_x<factor>.npy), decoding and caching on first use."""
    root = root or data_root()
    cache = cache or cache_dir()
    paths = tile_paths(root, split)[:limit]
    name = f"{split}_x{factor}" + (f"_first{limit}" if limit else "") + ".npy"
    path = cache / name
    if not path.exists():
        cache.mkdir(parents=True, exist_ok=True)
        tiles = np.stack([decode_tile(p, factor) for p in paths])
        with atomic_path(path) as tmp:  # workers filling the cache at once: the last one wins
            np.save(tmp, tiles)
    tiles = np.load(path, mmap_mode="r")
    if len(tiles) != len(paths):
        raise RuntimeError(f"{path} holds {len(tiles)} tiles, {root / split} has {len(paths)}; "
                           "delete the stale cache")
    return tiles


@dataclass
class TileStore:
    """Tiles (T, 6, H, W) uint8 with their ground sample distance in metres per pixel."""

    rasters: np.ndarray
    gsd: float

    @classmethod
    def from_config(cls, config: dict, split: str, limit: int | None = None) -> "TileStore":
        data = config["data"]
        rasters = load_tiles(split, data["downsample"], data_root(config), cache_dir(config),
                             limit)
        return cls(rasters, data["tile_gsd_m"] * data["downsample"])

    def __len__(self) -> int:
        return len(self.rasters)

    @property
    def size_m(self) -> tuple[float, float]:
        """(width, height) of a tile in metres."""
        return self.rasters.shape[3] * self.gsd, self.rasters.shape[2] * self.gsd

    def transform(self, tile: int) -> GeoTransform:
        return GeoTransform(x0=tile * TILE_SPACING_M, y0=self.size_m[1], gsd=self.gsd)

    def raster(self, tile: int) -> torch.Tensor:
        return torch.from_numpy(np.array(self.rasters[tile], dtype=np.float32))

    def moved_towards_middle(self, poses: "Poses", distance, direction) -> "Poses":
        """``poses`` moved by ``distance`` metres along ``direction`` (radians), each axis's sign
        turned towards its tile's middle, so that a view near an edge stays on its tile; same
        tile, yaw and footprint."""
        width, height = self.size_m
        towards_x = np.where(poses.x - poses.tile * TILE_SPACING_M < width / 2, 1.0, -1.0)
        towards_y = np.where(poses.y < height / 2, 1.0, -1.0)
        return Poses(poses.tile, poses.x + towards_x * np.abs(distance * np.cos(direction)),
                     poses.y + towards_y * np.abs(distance * np.sin(direction)), poses.yaw, poses.footprint)

    def sample_centres(self, tiles: np.ndarray, margin_m: float, rng: np.random.Generator):
        """Uniform positions at least ``margin_m`` from the edges of the given tiles."""
        width, height = self.size_m
        if 2 * margin_m >= min(width, height):
            raise ValueError(f"margin {margin_m:.1f} m does not fit a {width:.0f} m tile")
        x = tiles * TILE_SPACING_M + rng.uniform(margin_m, width - margin_m, len(tiles))
        y = rng.uniform(margin_m, height - margin_m, len(tiles))
        return x, y


@dataclass
class Poses:
    """Views to render: tile index, centre (m), yaw (rad), footprint (m); all shape (N,)."""

    tile: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    footprint: np.ndarray

    def __len__(self) -> int:
        return len(self.tile)

    def __getitem__(self, index) -> "Poses":
        return Poses(self.tile[index], self.x[index], self.y[index], self.yaw[index],
                     self.footprint[index])


def render_poses(store: TileStore, poses: Poses, out_px: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(aerial views, map views), each (N, 3, out_px, out_px) float32 in 0–255, rendered
    together from one six-channel raster per tile so both share the pose exactly."""
    views = torch.empty(len(poses), 6, out_px, out_px)
    for tile in np.unique(poses.tile):
        rows = np.flatnonzero(poses.tile == tile)
        views[rows] = render_views(store.raster(int(tile)), store.transform(int(tile)),
                                   poses.x[rows], poses.y[rows], poses.yaw[rows],
                                   poses.footprint[rows], out_px)
    return views[:, :3].contiguous(), views[:, 3:].contiguous()


def evaluation_poses(store: TileStore, count: int, footprint_m: float, seed: int) -> Poses:
    """``count`` unaugmented views: random tile, position and yaw in [0, 2π), nominal footprint."""
    rng = np.random.default_rng(seed)
    tiles = rng.integers(0, len(store), count)
    x, y = store.sample_centres(tiles, footprint_m / math.sqrt(2), rng)
    return Poses(tiles, x, y, rng.uniform(0, 2 * math.pi, count), np.full(count, footprint_m))


def random_erasing(batch: torch.Tensor, fill: torch.Tensor, p: float, area: tuple[float, float],
                   aspect: tuple[float, float], generator: torch.Generator,
                   attempts: int = 10) -> torch.Tensor:
    """torchvision-style RandomErasing, independently per image: with probability ``p`` a
    rectangle of U(area) of the image and log-uniform aspect is set to ``fill`` (per channel;
    the branch mean, which is 0 after normalisation, as torchvision's default value=0). Like
    torchvision, up to ``attempts`` draws until the rectangle fits, else no erasing."""
    n, _, height, width = batch.shape
    shape = (n, attempts)
    target = torch.empty(shape).uniform_(*area, generator=generator) * height * width
    log_aspect = torch.empty(shape).uniform_(math.log(aspect[0]), math.log(aspect[1]),
                                             generator=generator)
    h = torch.sqrt(target * log_aspect.exp()).round().long()
    w = torch.sqrt(target / log_aspect.exp()).round().long()
    fits = (h < height) & (w < width)
    first = torch.argmax(fits.int(), dim=1, keepdim=True)
    h, w = h.gather(1, first)[:, 0], w.gather(1, first)[:, 0]
    erase = fits.any(dim=1) & (torch.rand(n, generator=generator) < p)
    top = (torch.rand(n, generator=generator) * (height - h + 1)).long()
    left = (torch.rand(n, generator=generator) * (width - w + 1)).long()
    rows = torch.arange(height).view(1, height, 1)
    cols = torch.arange(width).view(1, 1, width)
    mask = ((rows >= top.view(-1, 1, 1)) & (rows < (top + h).view(-1, 1, 1))
            & (cols >= left.view(-1, 1, 1)) & (cols < (left + w).view(-1, 1, 1))
            & erase.view(-1, 1, 1))
    return torch.where(mask.unsqueeze(1), fill.view(1, -1, 1, 1).to(batch.dtype), batch)


class TripletBatchSampler:
    """Batches of paper §IV.B: n random locations on random tiles (different tiles with
    ``distinct_tiles``, so no two locations share ground), K augmented views each (shift
    U(±shift) m per axis, footprint scale U(lo, hi), yaw = the location's base yaw, uniform in
    [0, 2π) so the map branch learns every orientation, plus N(0, jitter)). Every crop lies
    fully inside its tile. Samples are ordered location-major: row i·K + k.

    With ``rotation_negatives`` R > 0 the batch's maps gain n·R rows after the n·K paired ones:
    location i's first view turned by R distinct multiples of 45° (the loss's rotation
    negatives), the ``rotation_always`` ones among them. With ``shift_negatives`` S > 0, n·S
    more follow: the first view moved by U(``shift_negative_m``) metres on its own tile (shift
    negatives). With ``camera_residual.enabled`` and
    ``photometric.enabled`` the aerial views are warped (train.embedding.camera_residual) and
    augmented (train.embedding.photometric), in that order, before random erasing."""

    def __init__(self, store: TileStore, config: dict, seed: int):
        self.store = store
        self.data = config["data"]
        self.fill = {branch: torch.tensor(config["model"][branch]["mean"]) * 255
                     for branch in ("image", "map")}
        self.rng = np.random.default_rng(seed)
        self.generator = torch.Generator().manual_seed(seed)
        # Worst case over rotations: a square of side f reaches f/√2 from its centre.
        self.margin_m = (self.data["footprint_m"] * max(self.data["scale_range"]) / math.sqrt(2)
                         + self.data["shift_m"])
        if self.data["distinct_tiles"] and self.data["locations"] > len(store):
            raise ValueError(f"{self.data['locations']} locations need as many tiles; "
                             f"{len(store)} given")
        if not 0 <= self.data["rotation_negatives"] <= 7:
            raise ValueError("data.rotation_negatives must be in 0..7 (other multiples of 45°)")
        always = self.data["rotation_always"]
        if (len(set(always)) != len(always) or not all(t in range(1, 8) for t in always)
                or len(always) > self.data["rotation_negatives"]):
            raise ValueError("data.rotation_always must be distinct multiples of 45° in 1..7, "
                             "at most data.rotation_negatives of them")
        near, far = self.data["shift_negative_m"]
        # The first view's centre lies at least its worst-case reach from the tile's edges, and
        # the shift points towards the tile's middle, so the crop stays on the tile if the
        # shift is at most half the tile less that reach.
        reach = self.margin_m - self.data["shift_m"]
        if self.data["shift_negatives"] < 0:
            raise ValueError("data.shift_negatives must be ≥ 0")
        if self.data["shift_negatives"] and not (
                self.data["shift_m"] * math.sqrt(8) < near <= far <= min(store.size_m) / 2 - reach):
            raise ValueError(f"data.shift_negative_m must satisfy 2√2·shift_m "
                             f"({self.data['shift_m'] * math.sqrt(8):.1f} m) < near ≤ far ≤ "
                             f"{min(store.size_m) / 2 - reach:.1f} m (half the tile less a "
                             f"view's reach), not {near}, {far}")

    def poses(self) -> Poses:
        n, k = self.data["locations"], self.data["views"]
        rng = self.rng
        tiles = (rng.choice(len(self.store), n, replace=False) if self.data["distinct_tiles"]
                 else rng.integers(0, len(self.store), n))
        x, y = self.store.sample_centres(tiles, self.margin_m, rng)
        base_yaw = rng.uniform(0, 2 * math.pi, n)
        shift = rng.uniform(-self.data["shift_m"], self.data["shift_m"], (n, k, 2))
        scale = rng.uniform(*self.data["scale_range"], (n, k))
        jitter = rng.normal(0, math.radians(self.data["yaw_jitter_deg"]), (n, k))
        return Poses(np.repeat(tiles, k), (x[:, None] + shift[..., 0]).ravel(),
                     (y[:, None] + shift[..., 1]).ravel(), (base_yaw[:, None] + jitter).ravel(),
                     (self.data["footprint_m"] * scale).ravel())

    def rotated(self, poses: Poses) -> Poses:
        """Each location's first view turned by R distinct multiples of 45° (1..7): the
        ``rotation_always`` ones, then the rest drawn without replacement from the others."""
        n, k, r = self.data["locations"], self.data["views"], self.data["rotation_negatives"]
        always = np.asarray(self.data["rotation_always"], dtype=int)
        first = poses[np.arange(n) * k]
        others = np.setdiff1d(np.arange(1, 8), always)
        drawn = others[np.argsort(self.rng.random((n, len(others))), axis=1)[:, :r - len(always)]]
        turns = np.concatenate([np.broadcast_to(always, (n, len(always))), drawn], axis=1)
        rows = np.repeat(np.arange(n), r)
        return Poses(first.tile[rows], first.x[rows], first.y[rows],
                     first.yaw[rows] + turns.ravel() * (math.pi / 4), first.footprint[rows])

    def shifted(self, poses: Poses) -> Poses:
        """Each location's first view moved by S distances U(``shift_negative_m``) in uniform
        directions, each axis's sign turned towards the tile's middle; same yaw and footprint."""
        n, k, s = self.data["locations"], self.data["views"], self.data["shift_negatives"]
        first = poses[np.repeat(np.arange(n) * k, s)]
        distance = self.rng.uniform(*self.data["shift_negative_m"], n * s)
        return self.store.moved_towards_middle(first, distance, self.rng.uniform(0, 2 * math.pi, n * s))

    def sample(self) -> dict:
        poses = self.poses()
        images, maps = render_poses(self.store, poses, self.data["input_px"])
        negatives = ([self.rotated(poses)] if self.data["rotation_negatives"] else []) + (
            [self.shifted(poses)] if self.data["shift_negatives"] else [])
        for extra in negatives:
            _, extra_maps = render_poses(self.store, extra, self.data["input_px"])
            maps = torch.cat([maps, extra_maps])
        # The camera's geometry first, then its light and sensor.
        if self.data["camera_residual"]["enabled"]:
            images = camera_residual.augment(images, self.data["camera_residual"], self.generator)
        if self.data["photometric"]["enabled"]:
            images = photometric.augment(images, self.data["photometric"], self.generator)
        erasing = self.data["erasing"]
        images, maps = (random_erasing(views, self.fill[branch], erasing["p"], erasing["area"],
                                       erasing["aspect"], self.generator)
                        for views, branch in ((images, "image"), (maps, "map")))
        location = torch.arange(self.data["locations"]).repeat_interleave(self.data["views"])
        return {"images": images, "maps": maps, "location": location, "poses": poses}

    def state_dict(self) -> dict:
        return {"rng": self.rng.bit_generator.state, "generator": self.generator.get_state()}

    def load_state_dict(self, state: dict) -> None:
        self.rng.bit_generator.state = state["rng"]
        self.generator.set_state(state["generator"])
