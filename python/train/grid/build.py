"""Precompute the descriptor grid of an area (paper 1, §V.A).

    python -m train.grid --area demo --models models --out demo/grid.bin
    python -m train.grid --map city.tif --models models --out city.bin
    python -m train.grid --map city.png --crs EPSG:32633 --models models --out city.bin  # world file
    python -m train.grid --map city.tif --models models --out city.bin --workers 4          # local cluster
    python -m train.grid --map city.tif --models models --out city.bin --cluster tcp://host:8786

The map branch (ONNX, run with onnxruntime) describes the map crop at every node of a regular
lattice and at Θ orientations; the C++ filter interpolates between them. Crops are rendered with
the same view geometry as the training pairs (train.core.geometry.view_affines), each node's from a
window of the raster around it (render_node_views). The work goes in chunks
of lattice rows saved beside the output (OUT.partial/), so an interrupted run resumes where it
stopped; the grid appears under its final name only when complete. With --workers N or
--cluster ADDRESS the chunks are tasks on a Dask cluster (train.grid.distributed), and the file
is the same bytes.
"""
from __future__ import annotations

import argparse
import functools
import hashlib
import math
import shutil
import signal
import socket
import sys
import time
import zlib
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import onnx
import onnxruntime
import torch
import yaml
from tqdm import tqdm

from ..core.atomic import atomic_path, check_output, write_text
from ..core.geometry import GeoTransform, render_node_views
from ..core.raster import MapRaster, parse_crs, raster_tensor, read_map_raster
from ..embedding.quarter_turn import METADATA_KEY as QUARTER_TURNS_KEY, QuarterTurns
from ..sim.area import load_area_map
from .distributed import cluster_client, completed, threads_per_local_worker
from .format import DTYPE_CODES, DescriptorGrid, write_grid

# Defaults chosen from the interpolation-accuracy study (docs/grid_accuracy.md, with its numbers):
# the descriptors change fast with yaw, so the grid departs from the paper's 8 orientations
# towards 16, in int8. The spacing follows the embedding: 80 m suited v6, whose descriptor changed
# slowly with position; v7 was trained to tell a place from the block 45 m away, and through an
# 80 m grid it loses that (docs/results/embedding_v7).
DEFAULT_SPACING_M = 40.0
DEFAULT_ORIENTATIONS = 16
DEFAULT_DTYPE = "int8"


@dataclass(frozen=True)
class MapModel:
    """The map branch and the preprocessing contract from its ONNX metadata (docs/model_format.md)."""

    session: onnxruntime.InferenceSession
    footprint_m: float
    input_px: int
    radius: float
    sha256: str
    # How a quarter turn acts on the descriptors (train.embedding.quarter_turn); None when the
    # model's descriptors do not turn with the map.
    quarter_turns: QuarterTurns | None = None

    @classmethod
    def load(cls, path: Path, threads: int = 0) -> "MapModel":
        if not path.is_file():
            raise FileNotFoundError(f"no map model: {path}")
        metadata = {p.key: p.value for p in onnx.load(str(path), load_external_data=False).metadata_props}
        try:
            footprint, input_px, radius = (metadata[f"aerloc.{key}"] for key in ("footprint_m", "input_px", "radius"))
        except KeyError as missing:
            raise ValueError(f"{path}: no {missing.args[0]} in the ONNX metadata (export it with python -m train.export)") from None
        options = onnxruntime.SessionOptions()
        options.intra_op_num_threads = threads
        session = onnxruntime.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
        turns = QuarterTurns.from_metadata(metadata.get(QUARTER_TURNS_KEY),
                                           int(metadata.get("aerloc.embedding_dim", 0)))
        return cls(session, float(footprint), int(input_px), float(radius), sha256(path), turns)

    def describe(self, views: np.ndarray) -> np.ndarray:
        (out,) = self.session.run(None, {self.session.get_inputs()[0].name: views})
        return out


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def node_lattice(extent_m: float, spacing: float) -> tuple[int, float]:
    """Node count along one axis and the offset of the first node, centring the lattice."""
    count = int(math.floor(extent_m / spacing)) + 1
    return count, (extent_m - (count - 1) * spacing) / 2


class Lattice:
    """The grid nodes over a raster: W×H nodes, node (i, j) at origin + (i·Δ, −j·Δ)."""

    def __init__(self, raster: MapRaster, spacing: float):
        width_m, height_m = raster.size_m
        self.width, offset_x = node_lattice(width_m, spacing)
        self.height, offset_y = node_lattice(height_m, spacing)
        self.origin = (raster.transform.x0 + offset_x, raster.transform.y0 - offset_y)
        self.spacing = spacing

    def problem(self, raster: MapRaster, footprint_m: float) -> str | None:
        """Why this lattice makes no usable grid of ``raster`` (None: it does): fewer than 2×2
        nodes (no interpolation, no area for the particles), nodes closer than the map's pixels,
        or a map smaller than the model's footprint (every crop would reach off the map)."""
        width_m, height_m = raster.size_m
        size = f"the map is {width_m:.0f} m × {height_m:.0f} m"
        if min(width_m, height_m) < footprint_m:
            return f"{size}, smaller than the model's {footprint_m:g} m footprint"
        if self.spacing < raster.transform.gsd:
            return f"--spacing {self.spacing:g} m is finer than the map's {raster.transform.gsd:g} m pixels"
        if self.width < 2 or self.height < 2:
            return (f"{size}: at --spacing {self.spacing:g} m that is {self.width}×{self.height} nodes, a grid needs at "
                    f"least 2×2 (a smaller --spacing)")
        return None

    def row_positions(self, rows: range) -> tuple[np.ndarray, np.ndarray]:
        jj, ii = np.meshgrid(np.asarray(rows), np.arange(self.width), indexing="ij")
        return self.origin[0] + ii.ravel() * self.spacing, self.origin[1] - jj.ravel() * self.spacing


class ChunkStore:
    """Finished chunks of lattice rows in OUT.partial/, valid only for the job that made them."""

    def __init__(self, directory: Path, job: dict):
        self.directory = directory
        manifest = directory / "job.yaml"
        if directory.is_dir() and (not manifest.is_file() or yaml.safe_load(manifest.read_text()) != job):
            shutil.rmtree(directory)  # chunks of another model, raster or lattice: start again
        directory.mkdir(parents=True, exist_ok=True)
        self.reused_nodes = 0  # nodes taken from an earlier, interrupted run
        if not manifest.is_file():
            write_text(manifest, yaml.safe_dump(job))

    def path(self, index: int) -> Path:
        return self.directory / f"rows_{index:05d}.npy"

    def load(self, index: int) -> np.ndarray | None:
        path = self.path(index)
        if not path.is_file():
            return None
        part = np.load(path)
        self.reused_nodes += part.shape[0] * part.shape[1]
        return part

    def save(self, index: int, descriptors: np.ndarray) -> None:
        with atomic_path(self.path(index)) as tmp:
            np.save(tmp, descriptors)

    def remove(self) -> None:
        shutil.rmtree(self.directory, ignore_errors=True)


def describe_rows(raster: torch.Tensor, transform: GeoTransform, lattice: Lattice, rows: range,
                  model: MapModel, orientations: int, batch_views: int = 256) -> np.ndarray:
    """Descriptors of ``rows`` of the lattice: len(rows) × W × Θ × D. ``raster`` may be uint8:
    each node's Θ views render from a float window around that node alone
    (train.core.geometry.render_node_views), so a node's descriptors do not depend on how the
    rows are cut into chunks or batches."""
    x, y = lattice.row_positions(rows)
    # A model whose descriptors turn with the map describes the first quarter of the yaws; the
    # rest are its quarter turns, D^k f (train.embedding.quarter_turn), at no cost.
    turns = model.quarter_turns if orientations % 4 == 0 else None
    described = orientations // 4 if turns else orientations
    yaws = np.arange(described) * 2 * math.pi / orientations
    nodes_per_batch = max(1, batch_views // orientations)
    out = []
    for start in range(0, len(x), nodes_per_batch):
        nodes = slice(start, start + nodes_per_batch)
        views = render_node_views(raster, transform, x[nodes], y[nodes], yaws, model.footprint_m, model.input_px)
        out.append(model.describe(views.numpy().astype(np.float32)))
    desc = np.concatenate(out).reshape(len(rows) * lattice.width, described, -1)
    if turns:  # orientation k·Θ/4 + j is yaw j·2π/Θ turned by k quarter turns
        first = torch.from_numpy(desc)
        desc = torch.cat([turns.act(first, k) for k in range(4)], dim=1).numpy()
    return desc.reshape(len(rows), lattice.width, orientations, -1)


ROWS_PER_CHUNK = 4  # lattice rows per resumable chunk, and per task on a cluster
# How describe_rows renders a node's crops, recorded in a resumable build's job: chunks that an
# older renderer left (rounded differently) are discarded rather than mixed into the grid.
RENDERER = "node-window-2"


def model_input_raster(raster: MapRaster, model: MapModel) -> tuple[torch.Tensor, GeoTransform]:
    """The map raster as the map branch's crops sample it: box-downsampled close to the model's
    footprint_m / input_px, so that bilinear sampling does not alias (training crops do the same).
    Kept as uint8 (at factor 1 a view of the raster's own bytes): describe_rows takes float
    windows of it batch by batch."""
    factor = max(1, round(model.footprint_m / model.input_px / raster.transform.gsd))
    return raster_tensor(raster.image, raster.transform, factor, torch.uint8)


def row_chunks(lattice: Lattice, rows_per_chunk: int = ROWS_PER_CHUNK) -> list[range]:
    return [range(start, min(start + rows_per_chunk, lattice.height)) for start in range(0, lattice.height, rows_per_chunk)]


# describe(missing chunks {index: rows}) -> (index, H_chunk × W × Θ × D descriptors), in any order
ChunkDescriber = Callable[[dict[int, range]], Iterable[tuple[int, np.ndarray]]]


def compute_grid(raster: MapRaster, model: MapModel, spacing: float, orientations: int,
                 chunks: ChunkStore | None = None, rows_per_chunk: int = ROWS_PER_CHUNK,
                 progress: bool = True, describe: ChunkDescriber | None = None) -> DescriptorGrid:
    """The grid of ``raster``: chunks of lattice rows taken from ``chunks`` where an earlier run
    finished them, the others described here one after another or, through ``describe``,
    anywhere in any order (train.grid.distributed). Each chunk is the same array whoever
    computes it, so the grid is the same bytes either way."""
    lattice = Lattice(raster, spacing)
    parts: dict[int, np.ndarray] = {}
    missing: dict[int, range] = {}
    for index, rows in enumerate(row_chunks(lattice, rows_per_chunk)):
        part = chunks.load(index) if chunks else None
        if part is None:
            missing[index] = rows
        else:
            parts[index] = part
    if describe is None:
        def describe(todo: dict[int, range]) -> Iterator[tuple[int, np.ndarray]]:
            tensor, transform = model_input_raster(raster, model)
            for index, rows in todo.items():
                yield index, describe_rows(tensor, transform, lattice, rows, model, orientations)
    done_nodes = sum(part.shape[0] for part in parts.values()) * lattice.width
    with tqdm(total=lattice.width * lattice.height, initial=done_nodes, desc="grid", unit="node",
              disable=not progress) as bar:
        for index, part in describe(missing):
            if chunks:
                chunks.save(index, part)
            parts[index] = part
            bar.update(part.shape[0] * lattice.width)
    return DescriptorGrid(np.concatenate([parts[index] for index in sorted(parts)]), lattice.origin, spacing,
                          model.footprint_m, model.radius, model.input_px, raster.crs, model.sha256)


def load_raster(args) -> MapRaster:
    """The map raster that ``args`` names: .area, or .map with .crs (parsed options, a GridSource)."""
    if args.area:
        return MapRaster(*load_area_map(args.area))
    return read_map_raster(args.map, args.crs)


@dataclass(frozen=True)
class GridSource:
    """A grid build's inputs by reference, for a worker process that reads them itself
    (docs/grid_distributed.md), with the hashes that prove it read the client's."""

    area: Path | None
    map: Path | None
    crs: str | None
    model: Path
    model_sha256: str
    raster_crc32: int
    spacing: float
    orientations: int
    threads: int  # onnxruntime and torch threads per worker (0: their defaults)


@functools.lru_cache(maxsize=2)
def worker_inputs(source: GridSource) -> tuple[torch.Tensor, GeoTransform, Lattice, MapModel]:
    """The model, the prepared raster and the lattice, loaded once per worker process."""
    if source.threads > 0:
        torch.set_num_threads(source.threads)
    model = MapModel.load(source.model, source.threads)
    if model.sha256 != source.model_sha256:
        raise ValueError(f"{source.model} on worker {socket.gethostname()} is not the client's map model "
                         f"(sha256 {model.sha256[:12]}…, expected {source.model_sha256[:12]}…)")
    raster = load_raster(source)
    if zlib.crc32(raster.image.data) != source.raster_crc32:
        raise ValueError(f"the map raster {source.area or source.map} on worker {socket.gethostname()} is not the "
                         f"client's (crc32 differs)")
    tensor, transform = model_input_raster(raster, model)
    return tensor, transform, Lattice(raster, source.spacing), model


def describe_chunk(source: GridSource, rows: range) -> np.ndarray:
    """One task of a distributed build: the descriptors of ``rows``, exactly as compute_grid's."""
    tensor, transform, lattice, model = worker_inputs(source)
    return describe_rows(tensor, transform, lattice, rows, model, source.orientations)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m train.grid", description=__doc__.splitlines()[0])
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--area", type=Path, help="area directory (area.yaml and its map mosaic, train.area)")
    source.add_argument("--map", type=Path, help="georeferenced map raster: GeoTIFF, or an image with a world file")
    parser.add_argument("--crs", help="CRS of --map when the file does not record it, e.g. EPSG:32618")
    parser.add_argument("--models", type=Path, default=Path("models"), help="directory with map.onnx")
    parser.add_argument("--spacing", type=float, default=DEFAULT_SPACING_M, help="metres between grid nodes")
    parser.add_argument("--orientations", type=int, default=DEFAULT_ORIENTATIONS, help="Θ, yaw bins over 360°")
    parser.add_argument("--dtype", choices=tuple(DTYPE_CODES), default=DEFAULT_DTYPE)
    parser.add_argument("--threads", type=int, default=0,
                        help="onnxruntime threads (0: all cores; with --workers, the cores shared out; with "
                             "--cluster, per worker process)")
    cluster = parser.add_mutually_exclusive_group()
    cluster.add_argument("--workers", type=int,
                         help="build on a local Dask cluster of N worker processes (docs/grid_distributed.md)")
    cluster.add_argument("--cluster", metavar="ADDRESS",
                         help="build on the Dask cluster whose scheduler is at ADDRESS, e.g. tcp://host:8786")
    parser.add_argument("--out", required=True, type=Path)
    args = parser.parse_args(argv)
    chunks = None
    try:
        if not args.spacing > 0 or args.orientations < 1:
            raise ValueError("--spacing must be > 0 and --orientations ≥ 1")
        if args.workers is not None and args.workers < 1:
            raise ValueError(f"--workers {args.workers}: need at least 1")
        if args.crs:
            parse_crs(args.crs)  # before any work
        check_output(args.out, [path for path in (args.map, args.models / "map.onnx") if path])
        model = MapModel.load(args.models / "map.onnx", args.threads)
        raster = load_raster(args)
        if raster.reprojected_from:
            print(f"train.grid: {args.map} is in {raster.reprojected_from}, not metres: reprojected to {raster.crs} "
                  f"(UTM zone of its centre), {raster.transform.gsd:.3g} m pixels", file=sys.stderr)
        problem = Lattice(raster, args.spacing).problem(raster, model.footprint_m)
        if problem:
            raise ValueError(problem)
        job = {"model_sha256": model.sha256, "raster_shape": list(raster.image.shape),
               "raster_crc32": zlib.crc32(raster.image.data), "transform": list(vars(raster.transform).values()),
               "spacing": args.spacing, "orientations": args.orientations, "renderer": RENDERER}
        chunks = ChunkStore(args.out.with_name(args.out.name + ".partial"), job)
        started = time.perf_counter()
        where = ""
        if args.workers is None and args.cluster is None:
            grid = compute_grid(raster, model, args.spacing, args.orientations, chunks)
        else:
            threads = args.threads or (threads_per_local_worker(args.workers) if args.workers else 0)
            source = GridSource(args.area and args.area.resolve(), args.map and args.map.resolve(), args.crs,
                                (args.models / "map.onnx").resolve(), model.sha256, job["raster_crc32"],
                                args.spacing, args.orientations, threads)
            with cluster_client(args.cluster, args.workers) as client:
                where = (f" on {len(client.scheduler_info(n_workers=-1)['workers'])} Dask workers (cluster ready "
                         f"after {time.perf_counter() - started:.0f} s)")

                def on_cluster(todo: dict[int, range]) -> Iterator[tuple[int, np.ndarray]]:
                    return completed(client, describe_chunk, {index: (source, rows) for index, rows in todo.items()})

                grid = compute_grid(raster, model, args.spacing, args.orientations, chunks, describe=on_cluster)
        seconds = time.perf_counter() - started
        write_grid(grid, args.out, args.dtype)
        chunks.remove()
    except (OSError, ValueError, KeyError) as error:
        print(f"train.grid: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as interrupt:
        if chunks is None:
            raise  # nothing computed yet: train.core.interrupt says so
        print(f"train.grid: interrupted; finished chunks are kept in {chunks.directory}, run the same "
              f"command again to resume", file=sys.stderr)
        return 128 + getattr(interrupt, "signum", signal.SIGINT)
    crops = (grid.width * grid.height - chunks.reused_nodes) * grid.orientations
    resumed = f", resumed after {chunks.reused_nodes} nodes" if chunks.reused_nodes else ""
    area_km2 = math.prod(raster.size_m) / 1e6
    print(f"train.grid: {args.out}: {grid.width}×{grid.height} nodes × {grid.orientations} orientations × {grid.dim} "
          f"{args.dtype}, spacing {args.spacing:g} m, {args.out.stat().st_size / 1e6:.2f} MB for ≈{area_km2:.1f} km²; "
          f"{crops} map crops in {seconds:.0f} s{where} ({crops / max(seconds, 1e-9):.0f} crops/s{resumed})")
    return 0
