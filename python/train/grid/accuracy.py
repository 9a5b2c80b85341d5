"""How much does the descriptor grid lose? Interpolation accuracy against spacing Δ and Θ.

    python -m train.grid_accuracy --area demo --models models --out docs/grid_accuracy

At random poses (x, y, yaw) the map branch describes the map crop directly; the same descriptor is
then interpolated trilinearly (paper 1, §V.A, train.gridfile's reference implementation) from
lattice nodes at spacing Δ and Θ orientations, exactly as a grid file would hold them. Only the
8 neighbours of each pose are computed, so fine spacings cost no more than coarse ones.

Two errors are reported: the descriptor error |d_interp − d_direct|, and what the filter feels,
the change of the measurement distance z = |d_image − d_map| to the camera image's descriptor.
They are set against the scale of the signal: z at the true pose and z at a random wrong pose.
Writes JSON (every figure, with the arguments) and a PNG plot.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
import onnxruntime

from ..core.atomic import atomic_path, write_text
from ..core.geometry import render_views
from ..core.raster import raster_tensor
from ..sim.area import load_area
from .build import MapModel
from .format import BITS, DTYPE_CODES, DescriptorGrid, decode, encode

SPACINGS_M = (10, 20, 30, 40, 50, 60, 80, 100)
ORIENTATIONS = (4, 8, 16)
STORAGE_AREA_M2 = 50e6  # the paper quotes storage per 50 km²
QUANTISED = ("int8", "int4")  # element types whose interpolation error is also measured


def storage_per_area(spacing: float, orientations: int, dim: int, dtype: str, area_m2: float = STORAGE_AREA_M2) -> float:
    """Bytes of descriptor data for ``area_m2`` of ground (header negligible)."""
    return area_m2 / spacing ** 2 * orientations * dim * BITS[DTYPE_CODES[dtype]] / 8


def neighbour_views(x, y, yaw, origin, spacing, orientations):
    """The 2×2 lattice nodes around (x, y) and the 2 orientation bins around yaw: 8 (x, y, yaw)."""
    i0 = math.floor((x - origin[0]) / spacing)
    j0 = math.floor((origin[1] - y) / spacing)
    k0 = math.floor(yaw % (2 * math.pi) / (2 * math.pi / orientations))
    nodes = [(i0 + di, j0 + dj, (k0 + dk) % orientations) for dj in (0, 1) for di in (0, 1) for dk in (0, 1)]
    poses = [(origin[0] + i * spacing, origin[1] - j * spacing, k * 2 * math.pi / orientations) for i, j, k in nodes]
    return (i0, j0), nodes, poses


class CachedDescriptors:
    """Map-branch descriptors keyed by pose, so views shared between (Δ, Θ) settings run once."""

    def __init__(self, model: MapModel, raster, transform):
        self.model, self.raster, self.transform, self.cache = model, raster, transform, {}

    @staticmethod
    def key(pose):
        return tuple(round(v, 6) for v in pose)

    def compute(self, poses, batch=256):
        missing = list({self.key(p): p for p in poses if self.key(p) not in self.cache}.values())
        for start in range(0, len(missing), batch):
            chunk = np.array(missing[start:start + batch])
            views = render_views(self.raster, self.transform, chunk[:, 0], chunk[:, 1], chunk[:, 2],
                                 self.model.footprint_m, self.model.input_px)
            for pose, descriptor in zip(chunk, self.model.describe(views.numpy().astype(np.float32))):
                self.cache[self.key(tuple(pose))] = descriptor

    def __getitem__(self, pose):
        return self.cache[self.key(pose)]


def stored(values: np.ndarray, dtype: str, radius: float) -> np.ndarray:
    """``values`` as a grid file of ``dtype`` gives them back (rounded or quantised)."""
    data, scale = encode(values.astype(np.float32), dtype, radius)
    return decode(data, DTYPE_CODES[dtype], scale).reshape(values.shape)


def interpolated(descriptors: CachedDescriptors, x, y, yaw, origin, spacing, orientations, dim,
                 dtype: str = "float32", radius: float = 32.0):
    """Trilinear interpolation from a 2×2×Θ grid holding the neighbours' descriptors, stored as
    ``dtype``."""
    (i0, j0), nodes, poses = neighbour_views(x, y, yaw, origin, spacing, orientations)
    values = np.zeros((2, 2, orientations, dim), np.float32)
    for (i, j, k), pose in zip(nodes, poses):
        values[j - j0, i - i0, k] = descriptors[pose]
    values = stored(values, dtype, radius)
    local = DescriptorGrid(values, (origin[0] + i0 * spacing, origin[1] - j0 * spacing), spacing, 0.0, 32.0, 0, "")
    return local.interpolate(x, y, yaw)


def study(area, model: MapModel, image_session, poses: int, seed: int, spacings, orientation_counts) -> dict:
    factor = max(1, round(model.footprint_m / model.input_px / area.transform.gsd))
    raster, transform = raster_tensor(area.map, area.transform, factor)
    descriptors = CachedDescriptors(model, raster, transform)
    rng = np.random.default_rng(seed)
    width_m, height_m = area.size_m
    margin = max(spacings) + model.footprint_m  # every neighbour crop lies inside the area
    xs = area.transform.x0 + rng.uniform(margin, width_m - margin, poses)
    ys = area.transform.y0 - rng.uniform(margin, height_m - margin, poses)
    yaws = rng.uniform(-math.pi, math.pi, poses)
    origin = (area.transform.x0, area.transform.y0)
    direct_poses = list(zip(xs, ys, yaws))
    needed = list(direct_poses)
    for spacing in spacings:
        for orientations in orientation_counts:
            for pose in direct_poses:
                needed += neighbour_views(*pose, origin, spacing, orientations)[2]
    descriptors.compute(needed)
    direct = np.array([descriptors[p] for p in direct_poses], np.float64)
    dim = direct.shape[1]

    aerial, aerial_transform = raster_tensor(area.aerial, area.transform, factor)
    camera = render_views(aerial, aerial_transform, xs, ys, yaws, model.footprint_m, model.input_px)
    (image,) = image_session.run(None, {image_session.get_inputs()[0].name: camera.numpy().astype(np.float32)})
    z_true = np.linalg.norm(image - direct, axis=1)
    z_wrong = np.linalg.norm(image - np.roll(direct, 1, axis=0), axis=1)

    quantisation = {dtype: np.linalg.norm(stored(direct, dtype, model.radius) - direct, axis=1)
                    for dtype in QUANTISED}

    def errors(estimate):
        error = np.linalg.norm(estimate - direct, axis=1)
        z_error = np.abs(np.linalg.norm(image - estimate, axis=1) - z_true)
        return {"descriptor_error_median": float(np.median(error)),
                "descriptor_error_p90": float(np.percentile(error, 90)),
                "z_error_median": float(np.median(z_error)), "z_error_p90": float(np.percentile(z_error, 90))}

    rows = []
    for spacing in spacings:
        for orientations in orientation_counts:
            estimate = {dtype: np.array([interpolated(descriptors, *p, origin, spacing, orientations, dim, dtype,
                                                      model.radius) for p in direct_poses])
                        for dtype in ("float32", *QUANTISED)}
            rows.append({"spacing_m": spacing, "orientations": orientations, **errors(estimate["float32"]),
                         "stored": {dtype: errors(estimate[dtype]) for dtype in QUANTISED},
                         "mb_per_50km2": {dtype: storage_per_area(spacing, orientations, dim, dtype) / 1e6
                                          for dtype in DTYPE_CODES}})
    return {"poses": poses, "seed": seed, "map_crops": len(descriptors.cache),
            "z_true_median": float(np.median(z_true)), "z_wrong_median": float(np.median(z_wrong)),
            **{f"{dtype}_error_median": float(np.median(e)) for dtype, e in quantisation.items()},
            **{f"{dtype}_error_max": float(e.max()) for dtype, e in quantisation.items()},
            "paper_mb_per_50km2": 5.8, "rows": rows}


def plot(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2))
    counts = sorted({r["orientations"] for r in result["rows"]})
    colours = dict(zip(counts, plt.rcParams["axes.prop_cycle"].by_key()["color"]))
    for orientations in counts:
        rows = [r for r in result["rows"] if r["orientations"] == orientations]
        spacing = [r["spacing_m"] for r in rows]
        left.plot(spacing, [r["descriptor_error_median"] for r in rows], "o-", color=colours[orientations],
                  label=f"Θ={orientations}: |Δd|")
        left.plot(spacing, [r["z_error_median"] for r in rows], "s--", color=colours[orientations],
                  label=f"Θ={orientations}: |Δz|")
    left.axhline(result["z_true_median"], color="k", lw=1, label="z at the true pose")
    left.axhline(result["z_wrong_median"], color="k", lw=1, ls=":", label="z at a wrong pose")
    left.set(xlabel="grid spacing Δ (m)", ylabel="descriptor units (radius 32), medians",
             title=f"Interpolation error at {result['poses']} random poses")
    left.legend(fontsize=7, ncol=2)
    for orientations in (o for o in (8, 16) if o in counts):
        rows = [r for r in result["rows"] if r["orientations"] == orientations]
        for dtype, style in (("float16", "--"), ("int8", "-"), ("int4", "-.")):
            right.semilogy([r["spacing_m"] for r in rows], [r["mb_per_50km2"][dtype] for r in rows], "o" + style,
                           color=colours[orientations], label=f"Θ={orientations}, {dtype}")
    right.axhline(result["paper_mb_per_50km2"], color="k", ls=":", label="paper: 5.8 MB")
    right.axhline(3.0, color="r", ls=":", label="goal: 3 MB")
    right.set(xlabel="grid spacing Δ (m)", ylabel="MB per 50 km²", title="Storage")
    right.legend(fontsize=8)
    figure.tight_layout()
    with atomic_path(path) as tmp:
        figure.savefig(tmp, dpi=110)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--area", type=Path, default=Path("demo"))
    parser.add_argument("--models", type=Path, default=Path("models"))
    parser.add_argument("--poses", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--spacings", type=float, nargs="+", default=SPACINGS_M)
    parser.add_argument("--orientations", type=int, nargs="+", default=ORIENTATIONS)
    parser.add_argument("--out", type=Path, required=True, help="output prefix: OUT.json and OUT.png")
    args = parser.parse_args(argv)
    try:
        model = MapModel.load(args.models / "map.onnx")
        image_session = onnxruntime.InferenceSession(str(args.models / "image.onnx"), providers=["CPUExecutionProvider"])
        result = study(load_area(args.area), model, image_session, args.poses, args.seed, args.spacings, args.orientations)
    except (OSError, ValueError) as error:
        print(f"train.grid_accuracy: {error}", file=sys.stderr)
        return 1
    result["arguments"] = {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_text(args.out.with_suffix(".json"), json.dumps(result, indent=2))
    plot(result, args.out.with_suffix(".png"))
    print(f"z at true pose {result['z_true_median']:.1f}, at a wrong pose {result['z_wrong_median']:.1f} (medians); "
          f"quantisation error median int8 {result['int8_error_median']:.3f}, int4 {result['int4_error_median']:.3f}")
    print("Δ m  Θ   |Δd| med  p90   |Δz| med  p90   |Δz| med int8 int4   MB/50km²: float32 float16 int8 int4")
    for r in result["rows"]:
        mb, q = r["mb_per_50km2"], r["stored"]
        print(f"{r['spacing_m']:4g} {r['orientations']:2d}   {r['descriptor_error_median']:6.2f} {r['descriptor_error_p90']:6.2f}"
              f"   {r['z_error_median']:6.2f} {r['z_error_p90']:6.2f}   {q['int8']['z_error_median']:9.2f} "
              f"{q['int4']['z_error_median']:4.2f}   {mb['float32']:7.2f} {mb['float16']:7.2f} {mb['int8']:6.2f} "
              f"{mb['int4']:6.2f}")
    return 0
