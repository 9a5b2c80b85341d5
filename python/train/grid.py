"""Precompute the descriptor grid of an area (paper 1, §V.A).

    python -m train.grid --area demo --models models --spacing 20 --out demo/grid.bin

The map branch (ONNX, run with onnxruntime) describes the map crop at every node of a regular
lattice and at Θ orientations; the C++ filter interpolates between them. Crops are rendered by
the same function as the training pairs (train.geometry.render_views).
"""
from __future__ import annotations

import argparse
import hashlib
import math
import sys
from pathlib import Path

import numpy as np
import onnxruntime
import yaml
from tqdm import tqdm

from .area import load_area
from .geometry import render_views
from .gridfile import DescriptorGrid, write_grid


def model_description(models: Path) -> dict:
    path = models / "model.yaml"
    if not path.is_file():
        raise FileNotFoundError(f"no model description: {path} (run python -m train.export)")
    return yaml.safe_load(path.read_text())


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def node_lattice(extent_m: float, spacing: float) -> tuple[int, float]:
    """Node count along one axis and the offset of the first node, centring the lattice."""
    count = int(math.floor(extent_m / spacing)) + 1
    return count, (extent_m - (count - 1) * spacing) / 2


def compute_grid(area, session, footprint_m: float, input_px: int, radius: float, spacing: float,
                 orientations: int, batch_nodes: int = 32, progress: bool = True) -> DescriptorGrid:
    # The model sees footprint_m over input_px pixels: box-downsample the map raster close to that
    # resolution first, so bilinear sampling does not alias (training crops do the same).
    factor = max(1, round(footprint_m / input_px / area.transform.gsd))
    raster, transform = area.raster("map", factor)
    width_m, height_m = area.size_m
    width, offset_x = node_lattice(width_m, spacing)
    height, offset_y = node_lattice(height_m, spacing)
    origin = (area.transform.x0 + offset_x, area.transform.y0 - offset_y)
    input_name = session.get_inputs()[0].name

    jj, ii = np.meshgrid(np.arange(height), np.arange(width), indexing="ij")
    nodes = np.stack([ii.ravel(), jj.ravel()], 1)
    yaws = np.arange(orientations) * 2 * math.pi / orientations
    chunks = []
    for start in tqdm(range(0, len(nodes), batch_nodes), desc="grid", unit="batch", disable=not progress):
        chunk = nodes[start:start + batch_nodes]
        x = origin[0] + chunk[:, 0] * spacing
        y = origin[1] - chunk[:, 1] * spacing
        views = render_views(raster, transform, np.repeat(x, orientations), np.repeat(y, orientations),
                             np.tile(yaws, len(chunk)), footprint_m, input_px)
        (out,) = session.run(None, {input_name: views.numpy().astype(np.float32)})
        chunks.append(out.reshape(len(chunk), orientations, -1))
    descriptors = np.concatenate(chunks).reshape(height, width, orientations, -1)
    return DescriptorGrid(descriptors, origin, spacing, footprint_m, radius, input_px, area.crs)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--area", required=True, type=Path, help="area directory (area.yaml, map raster)")
    parser.add_argument("--models", type=Path, default=Path("models"), help="directory with map.onnx and model.yaml")
    parser.add_argument("--spacing", type=float, default=20.0, help="metres between grid nodes")
    parser.add_argument("--orientations", type=int, default=8)
    parser.add_argument("--dtype", choices=("float32", "float16"), default="float32")
    parser.add_argument("--out", required=True, type=Path)
    args = parser.parse_args(argv)
    try:
        if args.spacing <= 0 or args.orientations < 1:
            raise ValueError("--spacing must be > 0 and --orientations ≥ 1")
        description = model_description(args.models)
        model_path = args.models / "map.onnx"
        if not model_path.is_file():
            raise FileNotFoundError(f"no map model: {model_path}")
        session = onnxruntime.InferenceSession(str(model_path), providers=["CPUExecutionProvider"])
        grid = compute_grid(load_area(args.area), session, float(description["footprint_m"]),
                            int(description["input_px"]), float(description["radius"]), args.spacing,
                            args.orientations)
        grid.model_hash = sha256(model_path)
        write_grid(grid, args.out, args.dtype)
    except (OSError, ValueError, KeyError) as error:
        print(f"train.grid: {error}", file=sys.stderr)
        return 1
    print(f"train.grid: {args.out}: {grid.width}×{grid.height} nodes × {grid.orientations} orientations "
          f"× {grid.dim}, spacing {args.spacing:g} m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
