"""Evaluation harness: the paper's experiment (paper 1, §V.C–VI) on patchwork areas of real imagery.

    python -m train.evaluate flights --config python/train/configs/eval/paper.yaml --out out/eval/paper
    python -m train.flights --config ... --out ...              (the same)
    make evaluate                                               (the same, the paper config)

For every area of the config (an area spec, python -m train.area) and every appearance variant of
it (train.appearance), N trajectories with deterministic seeds are simulated (train.simulate:
lengths U(1, 7) km, about 4 km on average), written as LCM logs of aerloc.image_t frames and run
through `aerloc_node --log-in/--log-out` offline, in parallel over the cores. Each trajectory's
result (metrics JSON + tracks .npz) is written atomically under OUT/trajectories/, so a restarted
run skips the finished ones. At the end (or with --report-only) the results are summarised:
OUT/summary.json, OUT/summary.md (the table beside the paper's numbers and the issue's targets)
and the figures of the paper's Fig. 5 (OUT/*.png). --publish DIR copies the table and figures
(small) to DIR, e.g. docs/results.

Beside the paper's metrics, the harness reports per stage, so a shortfall can be located:
- odometry: visual odometry alone from the true start (final error, drift per distance,
  failures reported by the node);
- embedding: every k-th frame, the image branch's descriptor is compared with every grid entry
  of the area (all nodes, all orientations); the share of entries nearer than the truth's
  interpolated descriptor is the truth's rank (0 = best, 0.5 = chance);
- filter: convergence step, RMSE after it, and how often it loses track again.

Areas and grids are built once and cached (config `cache`, default out/eval/cache): areas keyed by
the spec's hash, grids by the map model's hash. The models are copied into OUT/models at the
first run so that a resumed run uses the same ones even if models/ changed meanwhile.
"""
from __future__ import annotations

import argparse
import copy
import hashlib
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
import zlib
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import replace
from pathlib import Path

import numpy as np
import yaml

from ..core.atomic import atomic_path, write_text
from ..core.config import REPO_ROOT, data_root
from .metrics import (CONVERGED_M, confidence_metrics, dead_reckoning, estimate_track, percentile, position_errors,
                      recovery_metrics, trajectory_metrics, yaw_errors_deg)

PAPER = {"converged_percent": 78.2, "within_200_percent": 61.4, "rmse_m": "50–100 (typical)",
         "yaw_rmse_deg": "5–10 (typical)", "step_ms": 75.0, "trajectories": 500}
# Issue 14's targets, on the headline (locked) columns.
TARGETS = {"locked_percent": 90.0, "locked_within_200_percent": 80.0, "median_rmse_locked_m": 30.0,
           "median_yaw_rmse_locked_deg": 3.0}

DEFAULT_CONFIG: dict = {
    "name": "eval",
    "seed": 6,
    "models": "models",
    "node": "build/aerloc_node",
    "node_args": [],
    "workers": 2,
    "cache": "out/eval/cache",
    "data_root": None,
    "grid_args": {},             # e.g. {spacing: 50, orientations: 8}; {} = train.grid's defaults
    # The second paper's measurement kinds (node_args --measurement brief|terrain-counts|object-counts):
    # each area's terrain map (python -m train.terrain_map) and the terrain and detector models.
    "terrain_map": False,
    "camera": {"footprint_m": 115.2, "image_px": 128},
    "length_km": [1.0, 7.0],
    "max_steps": 3000,
    "embedding_every": 10,
    "examples": 5,
    # Kidnapped aircraft (issue 8): {at_fraction: 0.5, distance_m: [2000, 3000]} makes every
    # trajectory of the config jump that far half way (train.simulate.Teleport); null: none.
    "teleport": None,
    "areas": [],
}


class ConfigError(ValueError):
    pass


# ---------------------------------------------------------------- configuration and plan

def load_eval_config(path: Path) -> dict:
    try:
        loaded = yaml.safe_load(Path(path).read_text())
    except yaml.YAMLError as error:
        raise ConfigError(f"{path}: not valid YAML ({str(error).splitlines()[0]})") from None
    if not isinstance(loaded, dict):
        raise ConfigError(f"{path}: an eval config is a YAML mapping")
    unknown = sorted(set(loaded) - set(DEFAULT_CONFIG))
    if unknown:
        raise ConfigError(f"{path}: unknown keys {', '.join(unknown)}")
    config = copy.deepcopy(DEFAULT_CONFIG)
    config.update(loaded)
    if not config["areas"]:
        raise ConfigError(f"{path}: no areas")
    names = set()
    for area in config["areas"]:
        if not isinstance(area, dict) or ("spec" in area) == ("dir" in area):
            raise ConfigError(f"{path}: every area needs either a spec (python -m train.area) or a dir (a built area)")
        unknown = sorted(set(area) - {"spec", "dir", "grid", "name", "trajectories", "variants"})
        if unknown:
            raise ConfigError(f"{path}: unknown area keys {', '.join(unknown)}")
        area.setdefault("trajectories", 100)
        area.setdefault("variants", {})
        if "spec" in area:
            spec_path = resolve_path(area["spec"])
            if not spec_path.is_file():
                raise ConfigError(f"{path}: area spec not found: {spec_path}")
            tiles = yaml.safe_load(spec_path.read_text()).get("tiles", [])
            default_name = yaml.safe_load(spec_path.read_text()).get("name")
        else:
            description = resolve_path(area["dir"]) / "area.yaml"
            if not description.is_file():
                raise ConfigError(f"{path}: no area at {resolve_path(area['dir'])} (area.yaml missing)")
            loaded_area = yaml.safe_load(description.read_text())
            tiles, default_name = loaded_area.get("source", {}).get("tiles", []), loaded_area.get("name")
        area.setdefault("name", default_name)
        if area["name"] in names:
            raise ConfigError(f"{path}: area {area['name']} appears twice")
        names.add(area["name"])
        train_tiles = [tile for tile in tiles if not str(tile).startswith("val/")]
        if train_tiles:
            raise ConfigError(f"area {area['name']}: evaluation areas take val tiles only, not {train_tiles[0]}")
        if "grid" in area and not resolve_path(area["grid"]).is_file():
            raise ConfigError(f"area {area['name']}: grid not found: {resolve_path(area['grid'])}")
        if not isinstance(area["trajectories"], int) or area["trajectories"] < 0:
            raise ConfigError(f"area {area['name']}: trajectories must be a count ≥ 0")
        from ..sim.appearance import resolve

        for variant, value in area["variants"].items():
            if variant == "none":
                raise ConfigError(f"area {area['name']}: 'none' is the base imagery, not a variant")
            try:
                resolve(variant_operations(variant, value))
            except ValueError as error:
                raise ConfigError(f"area {area['name']}: {error}") from None
    unknown = sorted(set(config["grid_args"]) - {"spacing", "orientations", "dtype"})
    if unknown:
        raise ConfigError(f"{path}: grid_args takes spacing, orientations and dtype, not {', '.join(unknown)}")
    lo, hi = config["length_km"]
    if not 0 < lo <= hi:
        raise ConfigError(f"{path}: length_km must be [lo, hi] with 0 < lo ≤ hi")
    if config["teleport"] is not None:
        config["teleport"] = teleport_config(config["teleport"], path)
    return config


def teleport_config(value, path) -> dict:
    """The config's teleport as {at_fraction, distance_m: [lo, hi]} (defaults: train.simulate.Teleport)."""
    from ..sim.simulate import Teleport

    if not isinstance(value, dict) or set(value) - {"at_fraction", "distance_m"}:
        raise ConfigError(f"{path}: teleport takes at_fraction and distance_m: [lo, hi]")
    default = Teleport()
    at = value.get("at_fraction", default.at_fraction)
    distance = value.get("distance_m", [default.distance_min_m, default.distance_max_m])
    if not (isinstance(at, (int, float)) and 0 < at < 1):
        raise ConfigError(f"{path}: teleport at_fraction must be in (0, 1)")
    if not (isinstance(distance, list) and len(distance) == 2 and 0 < distance[0] <= distance[1]):
        raise ConfigError(f"{path}: teleport distance_m must be [lo, hi] with 0 < lo ≤ hi")
    return {"at_fraction": float(at), "distance_m": [float(distance[0]), float(distance[1])]}


def resolve_path(value) -> Path:
    path = Path(value)
    return path if path.is_absolute() else (REPO_ROOT / path)


def variant_count(value) -> int:
    return int(value["trajectories"]) if isinstance(value, dict) else int(value)


def variant_operations(name: str, value):
    return value.get("operations", name) if isinstance(value, dict) else name


def trajectory_seed(base_seed: int, area: str, index: int) -> int:
    """Deterministic per (area, index); the variants of an area fly the same trajectories."""
    return int(np.random.SeedSequence([base_seed, zlib.crc32(area.encode()), index]).generate_state(1)[0])


def plan(config: dict, chunk: int = 10) -> list[dict]:
    """Every trajectory of the experiment: area, variant, index, seed, length. Ordered so that a
    run cut short still covers every group: base imagery first, then the variants, in chunks of
    ``chunk`` trajectories taken from each group in turn."""
    lo, hi = config["length_km"]
    base, variants = [], []
    for area in config["areas"]:
        base.append((area["name"], "none", "none", area["trajectories"]))
        variants += [(area["name"], name, variant_operations(name, value), variant_count(value))
                     for name, value in area["variants"].items()]
    jobs = []
    for groups in (base, variants):
        longest = max((count for *_, count in groups), default=0)
        for start in range(0, longest, chunk):
            for area, variant, operations, count in groups:
                for index in range(start, min(start + chunk, count)):
                    seed = trajectory_seed(config["seed"], area, index)
                    length_m = 1000 * float(np.random.default_rng(seed).uniform(lo, hi))
                    jobs.append({"area": area, "variant": variant, "operations": operations, "index": index,
                                 "seed": seed, "length_m": round(length_m, 1), "id": f"{area}__{variant}__{index:03d}"})
    return jobs


# ---------------------------------------------------------------- areas, grids, models

def file_hash(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def snapshot_models(config: dict, out: Path) -> Path:
    """OUT/models: the models of the first run (resumed runs keep them)."""
    target = out / "models"
    if (target / "map.onnx").is_file() and (target / "image.onnx").is_file():
        return target
    source = resolve_path(config["models"])
    names = ["image.onnx", "map.onnx", "model.yaml"]
    if config["terrain_map"]:
        names += ["terrain.onnx", "detector.onnx"]
    # The calibrated likelihood (python -m train.calibrate) travels with its model: the node reads it
    # from beside image.onnx.
    optional = [name for name in ("likelihood.yaml",) if (resolve_path(config["models"]) / name).is_file()]
    for name in names:
        if not (source / name).is_file():
            raise FileNotFoundError(f"model file missing: {source / name}")
    tmp = out / ".models.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    for name in names + optional:
        shutil.copyfile(source / name, tmp / name)
    os.replace(tmp, target)
    return target


def ensure_area(config: dict, area: dict, log=print) -> Path:
    """The area's mosaics under cache/areas/NAME, rebuilt when its spec changed."""
    from ..sim.area import write_area

    if "dir" in area:
        return resolve_path(area["dir"])
    spec_path = resolve_path(area["spec"])
    spec_text = spec_path.read_text()
    directory = resolve_path(config["cache"]) / "areas" / area["name"]
    stamp = directory / "spec.sha256"
    digest = hashlib.sha256(spec_text.encode()).hexdigest()
    if not (stamp.is_file() and stamp.read_text().strip() == digest and (directory / "area.yaml").is_file()):
        log(f"flights: building area {area['name']} from {spec_path}")
        root = Path(config["data_root"]) if config["data_root"] else data_root()
        write_area(yaml.safe_load(spec_text), directory, root)
        write_text(stamp, digest + "\n")
    return directory


def ensure_grid(config: dict, area: dict, area_dir: Path, models: Path, log=print) -> Path:
    """The area's descriptor grid (python -m train.grid with its defaults) under
    cache/grids/NAME.MAPHASH.SPACING-ORIENTATIONS-DTYPE.bin, computed once per map model and per
    set of grid defaults (they change as the grid tool evolves)."""
    if "grid" in area:
        return resolve_path(area["grid"])
    map_hash = file_hash(models / "map.onnx")[:12]
    label, arguments = grid_label(config["grid_args"])
    path = resolve_path(config["cache"]) / "grids" / f"{area['name']}.{map_hash}.{label}.bin"
    if not path.is_file():
        path.parent.mkdir(parents=True, exist_ok=True)
        log(f"flights: computing the grid of {area['name']} → {path} (minutes)")
        start = time.monotonic()
        result = subprocess.run([sys.executable, "-m", "train.grid", "--area", str(area_dir), "--models", str(models),
                                 "--out", str(path), *arguments], cwd=REPO_ROOT / "python", stderr=subprocess.PIPE,
                                text=True)
        if result.returncode != 0:
            raise RuntimeError(f"train.grid failed for {area['name']}: {result.stderr.strip().splitlines()[-1:]}")
        log(f"flights: grid of {area['name']} took {time.monotonic() - start:.0f} s")
    return path


def ensure_terrain_map(config: dict, area: dict, area_dir: Path, log=print) -> Path:
    """The area's terrain map (python -m train.terrain_map with its defaults) under
    cache/terrain_maps/NAME.DECODING.tmap, made once per colour-decoding table."""
    from ..terrain.classes import decoding_sha256

    path = resolve_path(config["cache"]) / "terrain_maps" / f"{area['name']}.{decoding_sha256()[:12]}.tmap"
    if not path.is_file():
        path.parent.mkdir(parents=True, exist_ok=True)
        log(f"flights: decoding the terrain map of {area['name']} → {path}")
        result = subprocess.run([sys.executable, "-m", "train.terrain_map", "--area", str(area_dir), "--out", str(path)],
                                cwd=REPO_ROOT / "python", stderr=subprocess.PIPE, text=True)
        if result.returncode != 0:
            raise RuntimeError(f"train.terrain_map failed for {area['name']}: {result.stderr.strip().splitlines()[-1:]}")
    return path


def grid_label(grid_args: dict | None = None) -> tuple[str, list[str]]:
    """The grid's spacing, orientations and element type as a cache label (e.g. '80m-16-int8':
    train.grid's defaults, overridden by ``grid_args``) and the train.grid options for them."""
    from ..grid import build as grid

    names = {"spacing": "DEFAULT_SPACING_M", "orientations": "DEFAULT_ORIENTATIONS", "dtype": "DEFAULT_DTYPE"}
    values = {key: (grid_args or {}).get(key, getattr(grid, name, None)) for key, name in names.items()}
    arguments = [item for key, value in (grid_args or {}).items() for item in (f"--{key}", str(value))]
    if None in values.values():
        return "default" + "".join(arguments).replace("--", "-"), arguments
    return f"{float(values['spacing']):g}m-{values['orientations']}-{values['dtype']}", arguments


# ---------------------------------------------------------------- one trajectory (worker)

_CACHE: dict = {}


def _area_for(job: dict):
    """The (variant) area, its aerial raster and grid, cached per worker process."""
    from ..sim.appearance import apply_variant
    from ..sim.area import load_area
    from ..grid.format import read_grid

    key = (job["area_dir"], job["variant"])
    if _CACHE.get("key") != key:
        _CACHE.clear()
        area = load_area(job["area_dir"])
        if job["variant"] != "none":
            area = replace(area, aerial=apply_variant(area.aerial, job["operations"], area.transform.gsd))
        _CACHE.update(key=key, area=area, raster=area.raster("aerial"))
    if _CACHE.get("grid_path") != job["grid"]:
        grid = read_grid(job["grid"])
        flat = grid.descriptors.reshape(-1, grid.dim).astype(np.float32)
        _CACHE.update(grid_path=job["grid"], grid=grid, grid_flat=flat)
    return _CACHE["area"], _CACHE["raster"], _CACHE["grid"], _CACHE["grid_flat"]


def _image_session(model: str):
    if _CACHE.get("session_path") != model:
        import onnxruntime

        options = onnxruntime.SessionOptions()
        options.intra_op_num_threads = 1
        options.inter_op_num_threads = 1
        _CACHE["session"] = onnxruntime.InferenceSession(model, options, providers=["CPUExecutionProvider"])
        _CACHE["session_path"] = model
    return _CACHE["session"]


def node_view(frame: np.ndarray, metres_per_pixel: float, footprint_m: float, size: int) -> np.ndarray:
    """What the node's image branch sees of a camera frame (cpp/src/embedder.cpp,
    ImageEmbedder::crop_side_px): the centre square of side footprint / metres-per-pixel (at most
    the shorter side; the whole of it when the scale is unknown), box-resized to ``size``."""
    from PIL import Image

    height, width = frame.shape[:2]
    side = min(height, width)
    if metres_per_pixel > 0 and math.isfinite(metres_per_pixel):
        side = min(side, footprint_m / metres_per_pixel)
    side = max(1, int(math.floor(side + 0.5)))  # std::lround
    top, left = (height - side) // 2, (width - side) // 2
    return np.asarray(Image.fromarray(frame[top:top + side, left:left + side]).resize((size, size), Image.BOX))


def embedding_diagnostic(frames: np.ndarray, flight, grid, grid_flat: np.ndarray, model: str, every: int,
                         metres_per_pixel: np.ndarray) -> dict:
    """How well the image branch finds the true place on this area's grid, every ``every`` frames.

    Each frame is cut as the node cuts it (:func:`node_view`).
    rank = share of all grid entries (nodes × orientations) nearer to the image descriptor than
    the truth's interpolated descriptor."""
    if every <= 0:
        return {}
    session = _image_session(model)
    steps = np.arange(0, len(frames), every)
    size = grid.input_px

    images = np.stack([node_view(frames[s], float(metres_per_pixel[s]), grid.footprint_m, size) for s in steps])
    inputs = images.astype(np.float32).transpose(0, 3, 1, 2)
    descriptors = np.concatenate([session.run(None, {session.get_inputs()[0].name: inputs[i:i + 64]})[0]
                                  for i in range(0, len(inputs), 64)])
    true_d, ranks = [], []
    for descriptor, step in zip(descriptors, steps):
        truth = grid.interpolate(flight.x[step], flight.y[step], flight.yaw[step])
        if truth is None:
            continue
        d_true = float(np.linalg.norm(descriptor - truth))
        d_all = np.linalg.norm(grid_flat - descriptor, axis=1)
        true_d.append(d_true)
        ranks.append(float(np.mean(d_all < d_true)))
    return {"embedding_steps": [int(s) for s in steps[:len(ranks)]], "embedding_rank": ranks,
            "embedding_true_distance": true_d}


def read_node_log(path: Path) -> dict:
    import lcm

    from ..runtime.messages import aerloc

    types = {"AERLOC_POSE": aerloc.pose_t, "AERLOC_ODOMETRY": aerloc.odometry_t, "AERLOC_STATUS": aerloc.status_t}
    out = {channel: {} for channel in types}
    for event in lcm.EventLog(str(path), "r"):
        if event.channel in types:
            message = types[event.channel].decode(event.data)
            out[event.channel][int(message.utime)] = message
    return out


def run_trajectory(job: dict) -> dict:
    """simulate → LCM log → aerloc_node offline → metrics, for one trajectory; writes
    RESULT.json and RESULT.npz atomically and returns the metrics."""
    from ..sim.simulate import FlightParameters, Teleport, render_camera, simulate_flight, step_utimes, write_image_log

    started = time.monotonic()
    area, raster, grid, grid_flat = _area_for(job)
    teleport = job.get("teleport")
    flight = simulate_flight(
        area, job["max_steps"], np.random.default_rng(job["seed"]), FlightParameters(), distance_m=job["length_m"],
        teleport=Teleport(teleport["at_fraction"], *teleport["distance_m"]) if teleport else None,
        # Its own stream: before the jump the flight is the one the same seed flies without it.
        teleport_rng=np.random.default_rng([job["seed"], 1]) if teleport else None)
    frames = render_camera(area, flight, job["footprint_m"], job["image_px"], raster=raster)
    mpp = job["footprint_m"] * flight.scale / job["image_px"]
    utimes = step_utimes(len(flight))
    truth = {"utime": np.array(utimes, dtype=np.int64), "x": flight.x, "y": flight.y, "yaw": flight.yaw}
    result = {key: job[key] for key in ("id", "area", "variant", "index", "seed", "length_m")}
    result["teleport"] = teleport
    with tempfile.TemporaryDirectory(prefix="aerloc_flight_", dir=job.get("work_dir")) as work:
        log_in, log_out = Path(work) / "in.lcmlog", Path(work) / "out.lcmlog"
        write_image_log(log_in, frames, utimes, mpp)
        render_s = time.monotonic() - started
        command = [job["node"], "--grid", job["grid"], "--model", job["model"], "--log-in", str(log_in),
                   "--log-out", str(log_out), "--seed", str(job["seed"] % 2_000_000_000), *job["node_args"]]
        node_start = time.monotonic()
        process = subprocess.run(command, capture_output=True, text=True)
        node_s = time.monotonic() - node_start
        if process.returncode != 0:
            result["error"] = f"aerloc_node exit {process.returncode}: " + " | ".join(process.stderr.strip().splitlines()[-2:])
            messages = None
        else:
            messages = read_node_log(log_out)
    if messages is not None:
        poses, odometry, statuses = messages["AERLOC_POSE"], messages["AERLOC_ODOMETRY"], messages["AERLOC_STATUS"]
        estimate = estimate_track(truth, poses)
        vo = dead_reckoning(truth, odometry)
        result.update(trajectory_metrics(truth, estimate, vo))
        status = statuses[max(statuses)] if statuses else None
        flags = np.array([bool(poses[u].converged) if u in poses else False for u in utimes])
        # The filter's state per step: the position spread the node's flag thresholds
        # (sqrt of the largest eigenvalue of the x-y covariance), and the recovery monitor.
        spread = np.array([math.sqrt(max(0.0, float(np.linalg.eigvalsh(np.array(poses[u].covariance)[:2, :2])[-1])))
                           if u in poses else np.nan for u in utimes])
        cluster_weight = np.array([float(getattr(poses[u], "cluster_weight", np.nan)) if u in poses else np.nan
                                   for u in utimes])
        recovering = np.array([bool(statuses[u].recovering) if u in statuses else False for u in utimes])
        injected = np.array([int(statuses[u].particles_injected) if u in statuses else 0 for u in utimes])
        lost = np.array([float(statuses[u].lost_probability) if u in statuses else np.nan for u in utimes])
        errors = position_errors(estimate, truth)
        result.update({
            "poses_received": len(poses),
            "mean_step_ms": float(status.mean_step_ms) if status is not None else None,
            "odometry_failures": int(status.odometry_failures) if status is not None else None,
            "node_converged_flag_at_end": bool(flags[-1]),
            # The node claims convergence while the error is above 95 m: over-confidence.
            "flag_wrong_fraction": float(np.mean(errors[flags] >= CONVERGED_M)) if flags.any() else None,
            "final_particles": int(poses[utimes[-1]].particles) if utimes[-1] in poses else None,
            "recovering_steps": int(recovering.sum()),
            "particles_injected": int(injected.sum()),
            "confidence": confidence_metrics(errors, flags, flight.teleport_step),
        })
        if flight.teleport_step is not None:
            result.update(teleport_m=flight.teleport_m, **recovery_metrics(errors, flags, flight.teleport_step))
        diagnostic = embedding_diagnostic(frames, flight, grid, grid_flat, job["model"], job["embedding_every"],
                                          np.broadcast_to(mpp, len(frames)))
        ranks = diagnostic.get("embedding_rank", [])
        result["embedding_median_rank"] = float(np.median(ranks)) if ranks else None
        result["embedding_top1_percent"] = float(np.mean(np.array(ranks) < 0.01)) if ranks else None
        tracks = {"truth": np.stack([flight.x, flight.y, flight.yaw], 1), "estimate": estimate, "vo": vo,
                  "scale": flight.scale, "node_converged": flags, "spread": spread, "cluster_weight": cluster_weight,
                  "recovering": recovering,
                  "injected": injected, "lost_probability": lost,
                  "embedding_steps": np.array(diagnostic.get("embedding_steps", []), dtype=np.int64),
                  "embedding_rank": np.array(ranks)}
        with atomic_path(Path(job["result"]).with_suffix(".npz")) as tmp:
            np.savez_compressed(tmp, **tracks)
    result.update(render_s=round(render_s, 2), node_s=round(node_s, 2), total_s=round(time.monotonic() - started, 2))
    write_text(job["result"], json.dumps(result, indent=1) + "\n")
    return result


# ---------------------------------------------------------------- the experiment

def prepare(config: dict, out: Path, log=print) -> list[dict]:
    """Areas, grids and models ready; the full job list with their paths."""
    out.mkdir(parents=True, exist_ok=True)
    node = resolve_path(config["node"])
    if not node.is_file():
        raise FileNotFoundError(f"aerloc_node not found: {node} (make build)")
    models = snapshot_models(config, out)
    # The node too: a rebuild of build/ during a long run must not mix two versions in one table.
    node_copy = out / "bin" / "aerloc_node"
    if not node_copy.is_file():
        node_copy.parent.mkdir(exist_ok=True)
        with atomic_path(node_copy) as tmp:
            shutil.copy2(node, tmp)
    node = node_copy
    write_text(out / "config.yaml", yaml.safe_dump(config, sort_keys=False))
    paths, terrain_args = {}, {}
    for area in config["areas"]:
        area_dir = ensure_area(config, area, log)
        paths[area["name"]] = (area_dir, ensure_grid(config, area, area_dir, models, log))
        terrain_args[area["name"]] = ["--terrain-map", str(ensure_terrain_map(config, area, area_dir, log)),
                                      "--terrain-model", str(models / "terrain.onnx"),
                                      "--detector-model", str(models / "detector.onnx")] if config["terrain_map"] else []
    (out / "trajectories").mkdir(exist_ok=True)
    jobs = plan(config)
    for job in jobs:
        area_dir, grid = paths[job["area"]]
        job.update(area_dir=str(area_dir), grid=str(grid), model=str(models / "image.onnx"), node=str(node),
                   node_args=[str(a) for a in config["node_args"]] + terrain_args[job["area"]], max_steps=config["max_steps"],
                   footprint_m=config["camera"]["footprint_m"], image_px=config["camera"]["image_px"],
                   embedding_every=config["embedding_every"], result=str(out / "trajectories" / f"{job['id']}.json"),
                   work_dir=str(out), teleport=config["teleport"])
    return jobs


def finished(job: dict) -> bool:
    path = Path(job["result"])
    if not path.is_file():
        return False
    try:
        result = json.loads(path.read_text())
    except json.JSONDecodeError:
        return False
    return (result.get("seed") == job["seed"] and result.get("length_m") == job["length_m"]
            and result.get("teleport") == job.get("teleport") and "error" not in result)


def _worker_init() -> None:
    import torch

    torch.set_num_threads(1)  # one core per worker: the node runs beside it


def run_jobs(jobs: list[dict], workers: int, progress: bool = True) -> list[dict]:
    from tqdm import tqdm

    todo = [job for job in jobs if not finished(job)]
    results = []
    if not todo:
        return results
    bar = tqdm(total=len(todo), desc="flights", unit="flight", disable=not progress, dynamic_ncols=True)
    if workers <= 1:
        for job in todo:
            results.append(run_trajectory(job))
            bar.update()
    else:
        with ProcessPoolExecutor(workers, initializer=_worker_init) as pool:
            futures = {pool.submit(run_trajectory, job): job for job in todo}
            for future in as_completed(futures):
                try:
                    results.append(future.result())
                except Exception as error:  # one broken trajectory must not stop the run
                    job = futures[future]
                    results.append({"id": job["id"], "error": f"{type(error).__name__}: {error}"})
                bar.update()
                bar.set_postfix_str(results[-1]["id"])
    bar.close()
    return results


# ---------------------------------------------------------------- summary

def group_summary(results: list[dict]) -> dict:
    ok = [r for r in results if "error" not in r]
    n = len(ok)
    converged = [r for r in ok if r["converged_step"] is not None]
    pct = lambda k: 100.0 * k / n if n else None  # noqa: E731
    return {
        "trajectories": n,
        "failed_runs": len(results) - n,
        "mean_length_km": float(np.mean([r["distance_flown_m"] for r in ok]) / 1000) if n else None,
        "mean_steps": float(np.mean([r["steps"] for r in ok])) if n else None,
        "converged_percent": pct(len(converged)),
        "within_200_percent": pct(sum(r["converged_step"] < 200 for r in converged)),
        "stays_converged_percent": pct(sum(r["stays_converged_step"] is not None for r in ok)),
        # Headline (issue 14): locked = below 95 m from some step to the end; RMSE from that step.
        "locked_percent": pct(sum(r["stays_converged_step"] is not None for r in ok)),
        "locked_within_200_percent": pct(sum(r["stays_converged_step"] is not None and r["stays_converged_step"] < 200
                                             for r in ok)),
        "median_lock_step": percentile([r["stays_converged_step"] for r in ok], 50),
        "median_rmse_locked_m": percentile([r.get("rmse_stays_m") for r in ok], 50),
        "median_yaw_rmse_locked_deg": percentile([r.get("yaw_rmse_stays_deg") for r in ok], 50),
        "median_loss_of_lock": percentile([r.get("loss_of_lock_fraction") for r in ok], 50),
        "median_converged_step": percentile([r["converged_step"] for r in converged], 50),
        "median_rmse_m": percentile([r["rmse_m"] for r in converged], 50),
        "median_yaw_rmse_deg": percentile([r["yaw_rmse_deg"] for r in converged], 50),
        "median_rmse_stays_m": percentile([r.get("rmse_stays_m") for r in ok], 50),
        "median_yaw_rmse_stays_deg": percentile([r.get("yaw_rmse_stays_deg") for r in ok], 50),
        "yaw_rmse_below_45_percent": (100.0 * np.mean([r["yaw_rmse_deg"] < 45 for r in converged])
                                      if converged else None),
        "median_lost_fraction": percentile([r["lost_fraction_after_convergence"] for r in converged], 50),
        "mean_error_m": float(np.mean([r["mean_error_m"] for r in ok])) if n else None,
        "median_final_error_m": percentile([r["final_error_m"] for r in ok], 50),
        "vo_median_final_error_m": percentile([r["vo_final_error_m"] for r in ok], 50),
        "vo_median_drift_percent": percentile([r["vo_drift_percent"] for r in ok], 50),
        "vo_median_rmse_m": percentile([r["vo_rmse_m"] for r in ok], 50),
        "odometry_failure_percent": (100.0 * sum(r["odometry_failures"] or 0 for r in ok) / sum(r["steps"] for r in ok)
                                     if n else None),
        "embedding_median_rank": percentile([r["embedding_median_rank"] for r in ok], 50),
        "embedding_top1_percent": (100.0 * float(np.mean([r["embedding_top1_percent"] for r in ok
                                                          if r["embedding_top1_percent"] is not None]))
                                   if any(r.get("embedding_top1_percent") is not None for r in ok) else None),
        "node_flag_at_end_percent": pct(sum(bool(r.get("node_converged_flag_at_end")) for r in ok)),
        "flag_wrong_percent": (100.0 * percentile([r["flag_wrong_fraction"] for r in ok], 50)
                               if any(r.get("flag_wrong_fraction") is not None for r in ok) else None),
        "mean_step_ms": float(np.mean([r["mean_step_ms"] for r in ok if r["mean_step_ms"] is not None])) if n else None,
        "confidence": {segment: value for segment in ("all", "before_teleport", "after_teleport")
                       if (value := confidence_summary(ok, segment)) is not None},
        "kidnapped": kidnap_summary(ok),
    }


def confidence_summary(results: list[dict], segment: str = "all") -> dict | None:
    """The node's converged flag over a group (metrics.confidence_metrics per trajectory):
    false confidence = flagged while ≥ 95 m off, as a share of the trajectories where it happens
    at least once, of all steps and of the flagged steps; true confidence = the share of the
    steps below 95 m that are flagged."""
    parts = [r["confidence"][segment] for r in results if segment in (r.get("confidence") or {})]
    if not parts:
        return None
    total = {key: sum(part[key] for part in parts) for key in ("steps", "flagged", "false", "true", "below")}
    share = lambda a, b: 100.0 * a / b if b else None  # noqa: E731
    return {"trajectories": len(parts), "steps": total["steps"],
            "flagged_steps_percent": share(total["flagged"], total["steps"]),
            "false_trajectories_percent": share(sum(part["false"] > 0 for part in parts), len(parts)),
            "false_steps_percent": share(total["false"], total["steps"]),
            "flagged_wrong_percent": share(total["false"], total["flagged"]),
            "true_confidence_percent": share(total["true"], total["below"])}


def kidnap_summary(results: list[dict]) -> dict | None:
    """Kidnapped trajectories (metrics.recovery_metrics): the share that recovered (error back
    below 95 m from some step after the jump to the end), of all and of those that were tracking
    just before the jump, and the steps it took (median and quartiles over the recovered)."""
    kidnapped = [r for r in results if r.get("teleport_step") is not None]
    if not kidnapped:
        return None
    tracking = [r for r in kidnapped if r["tracking_at_teleport"]]
    steps = [r["recover_steps"] for r in kidnapped if r["recovered"]]
    share = lambda items: 100.0 * np.mean([r["recovered"] for r in items]) if items else None  # noqa: E731
    return {"trajectories": len(kidnapped),
            "mean_jump_m": float(np.mean([r["teleport_m"] for r in kidnapped])),
            "median_steps_after_teleport": percentile([r["steps_after_teleport"] for r in kidnapped], 50),
            "tracking_at_teleport_percent": 100.0 * len(tracking) / len(kidnapped),
            "recovered_percent": share(kidnapped), "recovered_of_tracking_percent": share(tracking),
            "recover_steps": [percentile(steps, q) for q in (25, 50, 75)],
            "flag_held_after_teleport_steps_median": percentile(
                [r["flag_held_after_teleport_steps"] for r in tracking], 50)}


SPREAD_THRESHOLDS_M = (20, 30, 40, 60, 80, 100)
CLUSTER_WEIGHTS = (0.0, 0.5, 0.7, 0.9)  # with pose_t.cluster_weight (issue 14); 0: the spread alone


def spread_sweep(jobs: list[dict]) -> dict | None:
    """What the filter's part of the flag would say with other thresholds, from the per-step
    spread (the heaviest cluster's, pose_t.covariance), cluster weight (pose_t.cluster_weight,
    where recorded) and likelihood monitor of the finished trajectories: flag = spread < T,
    weight ≥ W and lost_probability = 0 (particle_filter.cpp's rule without the monitor's settling
    and the localiser's confidence check, which only clear it further): false and true confidence
    per (T, W) over all their steps (and, for kidnapped trajectories, before and from the jump),
    and the spread's quartiles on the steps below and above 95 m."""
    errors, spreads, weights, lost, owners, after = [], [], [], [], [], []
    for k, job in enumerate(jobs):
        npz = Path(job["result"]).with_suffix(".npz")
        if not npz.is_file():
            continue
        tracks = np.load(npz)
        if "lost_probability" not in tracks:
            continue
        truth = {"x": tracks["truth"][:, 0], "y": tracks["truth"][:, 1]}
        errors.append(position_errors(tracks["estimate"], truth))
        spreads.append(tracks["spread"])
        weights.append(tracks["cluster_weight"] if "cluster_weight" in tracks else np.ones(len(tracks["spread"])))
        lost.append(tracks["lost_probability"] > 0)
        owners.append(np.full(len(tracks["spread"]), k))
        jump = json.loads(Path(job["result"]).read_text()).get("teleport_step")
        after.append(np.arange(len(tracks["spread"])) >= (jump if jump is not None else len(tracks["spread"])))
    if not errors:
        return None
    errors, spreads, weights = np.concatenate(errors), np.concatenate(spreads), np.concatenate(weights)
    lost, owners, after = np.concatenate(lost), np.concatenate(owners), np.concatenate(after)
    below = errors < CONVERGED_M

    def rows_for(window: np.ndarray) -> list[dict]:
        rows = []
        for threshold, weight in [(t, w) for w in CLUSTER_WEIGHTS for t in SPREAD_THRESHOLDS_M]:
            flag = (spreads < threshold) & (weights >= weight) & ~lost & window
            false = flag & ~below
            rows.append({"threshold_m": threshold, "min_weight": weight,
                         "flagged_steps_percent": 100.0 * flag.sum() / window.sum(),
                         "false_steps_percent": 100.0 * false.sum() / window.sum(),
                         "false_trajectories_percent": (100.0 * len(np.unique(owners[false]))
                                                        / len(np.unique(owners[window]))),
                         "flagged_wrong_percent": 100.0 * false.sum() / flag.sum() if flag.any() else None,
                         "true_confidence_percent": (100.0 * (flag & below).sum() / (below & window).sum()
                                                     if (below & window).any() else None)})
        return rows

    quartiles = lambda values: [float(v) for v in np.nanpercentile(values, [25, 50, 75])] if len(values) else None  # noqa: E731
    segments = {"before_teleport": rows_for(~after), "after_teleport": rows_for(after)} if after.any() else {}
    return {"trajectories": int(len(np.unique(owners))), "steps": int(len(errors)),
            "rows": rows_for(np.ones(len(errors), bool)), "segments": segments,
            "spread_quartiles_m": {"below_95": quartiles(spreads[below]), "above_95": quartiles(spreads[~below])}}


def summarise_results(config: dict, jobs: list[dict]) -> dict:
    results = {}
    for job in jobs:
        path = Path(job["result"])
        if path.is_file():
            results[job["id"]] = json.loads(path.read_text())
    groups: dict[tuple[str, str], list[dict]] = {}
    for job in jobs:
        if job["id"] in results:
            groups.setdefault((job["area"], job["variant"]), []).append(results[job["id"]])
    rows = []
    for (area, variant), items in groups.items():
        if variant == "none":
            rows.append({"area": area, "variant": variant, **group_summary(items)})
    # The variants fly the first N base trajectories: the base row restricted to those is their baseline.
    for (area, variant), items in groups.items():
        if variant == "none":
            continue
        if not any(r["area"] == area and r["variant"].startswith("none (first") for r in rows):
            count = max(len(v) for (a, name), v in groups.items() if a == area and name != "none")
            paired = [r for r in groups.get((area, "none"), []) if r.get("index", 0) < count]
            if paired:
                rows.append({"area": area, "variant": f"none (first {count})", **group_summary(paired)})
        rows.append({"area": area, "variant": variant, **group_summary(items)})
    base = [r for (area, variant), items in groups.items() if variant == "none" for r in items]
    # The embedding where convergence is decided: the truth's rank over the first 200 steps.
    for job in jobs:
        result = results.get(job["id"])
        npz = Path(job["result"]).with_suffix(".npz")
        if result is not None and job["variant"] == "none" and "error" not in result and npz.is_file():
            tracks = np.load(npz)
            early = tracks["embedding_rank"][tracks["embedding_steps"] < 200]
            result["embedding_top1_first200"] = float(np.mean(early < 0.01)) if len(early) else None
            result["odometry_failure_rate"] = result["odometry_failures"] / result["steps"] if result["steps"] else None
    overall = {"area": "all areas", "variant": "none", **group_summary(base)} if base else None
    targets = {}
    if overall and overall["trajectories"]:
        for key, bound in TARGETS.items():
            value = overall[key]
            ok = value is not None and (value >= bound if key.endswith("percent") else value <= bound)
            targets[key] = {"target": bound, "value": value, "met": bool(ok)}
    return {"config": config["name"], "planned": len(jobs), "done": len(results), "rows": rows, "overall": overall,
            "targets": targets, "paper": PAPER, "diagnosis": diagnosis(base),
            "spread_sweep": spread_sweep([job for job in jobs if job["id"] in results])}


LENGTH_BINS_KM = (1.0, 2.5, 4.0, 5.5, 7.0)


def diagnosis(base: list[dict]) -> dict:
    """Where the base-imagery trajectories fall short: convergence by trajectory length (a short
    flight has fewer steps to converge in) and the embedding's rank for the trajectories that
    converged and those that did not."""
    ok = [r for r in base if "error" not in r]
    by_length = []
    for lo, hi in zip(LENGTH_BINS_KM[:-1], LENGTH_BINS_KM[1:]):
        items = [r for r in ok if lo * 1000 <= r["distance_flown_m"] < hi * 1000 + 1]
        if items:
            by_length.append({"km": [lo, hi], "trajectories": len(items),
                              "converged_percent": 100.0 * np.mean([r["converged_step"] is not None for r in items]),
                              "within_200_percent": 100.0 * np.mean([r["converged_step"] is not None and r["converged_step"] < 200
                                                                     for r in items])})
    converged = [r for r in ok if r["converged_step"] is not None]
    never = [r for r in ok if r["converged_step"] is None]
    late = [r for r in converged if r["converged_step"] >= 200]
    def share(items, key):
        return percentile([r.get(key) for r in items], 50)

    return {"by_length": by_length,
            "embedding_top1_first200_median": {"converged": share(converged, "embedding_top1_first200"),
                                               "never_converged": share(never, "embedding_top1_first200")},
            "odometry_failure_rate_mean": {
                "converged": float(np.mean([r.get("odometry_failure_rate") or 0 for r in converged])) if converged else None,
                "never_converged": float(np.mean([r.get("odometry_failure_rate") or 0 for r in never])) if never else None},
            "embedding_median_rank": {"converged": percentile([r["embedding_median_rank"] for r in converged], 50),
                                      "converged_after_200": percentile([r["embedding_median_rank"] for r in late], 50),
                                      "never_converged": percentile([r["embedding_median_rank"] for r in never], 50)},
            "never_converged": [{"id": r.get("id"), "km": round(r["distance_flown_m"] / 1000, 2), "steps": r["steps"],
                                 "embedding_median_rank": r["embedding_median_rank"],
                                 "odometry_failures": r["odometry_failures"]} for r in never]}


def fmt(value, digits=1, suffix=""):
    if value is None:
        return "–"
    return f"{value:.{digits}f}{suffix}"


def markdown_table(summary: dict) -> str:
    """The headline table: locked (below 95 m from some step to the end), its step, the RMSE
    after it and the loss of lock, then the paper's first-pass convergence and RMSE after it."""
    header = ("| area | variant | trajectories (mean km) | locked | locked within 200 steps | median lock step | "
              "median RMSE after lock (m) | median yaw RMSE after lock (°) | loss of lock (median) | "
              "paper's converged (first < 95 m) | paper's within 200 steps | paper's median RMSE (m) | "
              "VO alone: median final error (m) | embedding: truth's median rank | ms/step |")
    lines = [header, "|" + "---|" * 15]
    rows = list(summary["rows"]) + ([summary["overall"]] if summary["overall"] else [])
    for row in rows:
        name = f"**{row['area']}**" if row["area"] == "all areas" else row["area"]
        loss = row.get("median_loss_of_lock")
        lines.append(f"| {name} | {row['variant']} | {row['trajectories']} ({fmt(row['mean_length_km'])}) | "
                     f"{fmt(row.get('locked_percent'), 1, '%')} | {fmt(row.get('locked_within_200_percent'), 1, '%')} | "
                     f"{fmt(row.get('median_lock_step'), 0)} | {fmt(row.get('median_rmse_locked_m'))} | "
                     f"{fmt(row.get('median_yaw_rmse_locked_deg'))} | {fmt(loss * 100 if loss is not None else None, 1, '%')} | "
                     f"{fmt(row['converged_percent'], 1, '%')} | {fmt(row['within_200_percent'], 1, '%')} | "
                     f"{fmt(row['median_rmse_m'])} | {fmt(row['vo_median_final_error_m'], 0)} | "
                     f"{fmt(row['embedding_median_rank'] * 100 if row['embedding_median_rank'] is not None else None, 2, '%')} | "
                     f"{fmt(row['mean_step_ms'])} |")
    lines.append(f"| *paper 1 (§VI)* | 3 years (Bristol) | {PAPER['trajectories']} (≈ 4) | – | – | – | – | – | – | "
                 f"{PAPER['converged_percent']}% | {PAPER['within_200_percent']}% | {PAPER['rmse_m']} | – | – | "
                 f"{PAPER['step_ms']:g} (8-core i7) |")
    if summary["targets"]:
        lines += ["", "| target (issue 14), all base areas | bound | measured | met |", "|---|---|---|---|"]
        names = {"locked_percent": "locked", "locked_within_200_percent": "locked within 200 steps",
                 "median_rmse_locked_m": "median position RMSE after lock (m)",
                 "median_yaw_rmse_locked_deg": "median yaw RMSE after lock (°)"}
        for key, target in summary["targets"].items():
            bound = f"≥ {target['target']:g}%" if key.endswith("percent") else f"≤ {target['target']:g}"
            lines.append(f"| {names[key]} | {bound} | {fmt(target['value'])} | {'yes' if target['met'] else '**no**'} |")
    return "\n".join(lines) + "\n"


def stage_table(summary: dict) -> str:
    """Where it falls short, stage by stage."""
    lines = ["| area | variant | odometry failures | VO drift (median, % of distance) | embedding: truth in top 1% of grid entries | "
             "lost after convergence (median share of steps) | node's converged flag set at the end | flag set while > 95 m (median share) | median step of convergence |",
             "|" + "---|" * 9]
    for row in summary["rows"]:
        lines.append(f"| {row['area']} | {row['variant']} | {fmt(row['odometry_failure_percent'], 1, '%')} | "
                     f"{fmt(row['vo_median_drift_percent'], 1, '%')} | {fmt(row['embedding_top1_percent'], 1, '%')} | "
                     f"{fmt(row['median_lost_fraction'] * 100 if row['median_lost_fraction'] is not None else None, 1, '%')} | "
                     f"{fmt(row['node_flag_at_end_percent'], 0, '%')} | {fmt(row['flag_wrong_percent'], 1, '%')} | "
                     f"{fmt(row['median_converged_step'], 0)} |")
    diag = summary.get("diagnosis") or {}
    if diag.get("by_length"):
        lines += ["", "| base imagery, by length | trajectories | converged | within 200 steps |", "|---|---|---|---|"]
        for item in diag["by_length"]:
            lines.append(f"| {item['km'][0]:g}–{item['km'][1]:g} km | {item['trajectories']} | "
                         f"{fmt(item['converged_percent'], 1, '%')} | {fmt(item['within_200_percent'], 1, '%')} |")
        ranks = diag["embedding_median_rank"]
        lines += ["", "Embedding rank of the truth (median over trajectories of the per-trajectory median): "
                  f"converged {fmt(100 * ranks['converged'] if ranks['converged'] is not None else None, 2, '%')}, "
                  f"converged only after step 200 {fmt(100 * ranks['converged_after_200'] if ranks['converged_after_200'] is not None else None, 2, '%')}, "
                  f"never converged {fmt(100 * ranks['never_converged'] if ranks['never_converged'] is not None else None, 2, '%')} "
                  f"({len(diag['never_converged'])} trajectories)."]
        early, odometry = diag["embedding_top1_first200_median"], diag["odometry_failure_rate_mean"]
        if early["converged"] is not None and early["never_converged"] is not None:
            lines += ["", "Over the first 200 steps, the truth is within the top 1% of grid entries in "
                      f"{100 * early['converged']:.0f}% of the sampled frames (median) of the trajectories that converge "
                      f"and {100 * early['never_converged']:.0f}% of those that never do; odometry fails on "
                      f"{100 * odometry['converged']:.1f}% vs {100 * odometry['never_converged']:.1f}% of their frames."]
    return "\n".join(lines) + "\n"


def confidence_table(summary: dict) -> str:
    """The node's converged flag (pose_t.converged) against the truth, per row; kidnapped rows
    also before / after the jump, and their recovery."""
    lines = ["| area | variant | steps | flag set | false confidence: trajectories | false confidence: steps | "
             "flagged steps that are wrong | true confidence (flagged, of steps < 95 m) |", "|" + "---|" * 8]
    for row in summary["rows"] + ([summary["overall"]] if summary["overall"] else []):
        for segment, value in (row.get("confidence") or {}).items():
            label = row["variant"] if segment == "all" else f"{row['variant']}, {segment.replace('_', ' ')}"
            lines.append(f"| {row['area']} | {label} | {value['steps']} | {fmt(value['flagged_steps_percent'], 1, '%')} | "
                         f"{fmt(value['false_trajectories_percent'], 1, '%')} | {fmt(value['false_steps_percent'], 2, '%')} | "
                         f"{fmt(value['flagged_wrong_percent'], 1, '%')} | {fmt(value['true_confidence_percent'], 1, '%')} |")
    kidnapped = [row for row in summary["rows"] + ([summary["overall"]] if summary["overall"] else [])
                 if row.get("kidnapped")]
    if kidnapped:
        lines += ["", "| area | variant | kidnapped (mean jump) | steps after the jump (median) | tracking at the jump | "
                  "recovered | recovered, of those tracking | steps to recover: median [q25–q75] | "
                  "flag still set after the jump (median steps) |", "|" + "---|" * 9]
        for row in kidnapped:
            k = row["kidnapped"]
            q25, q50, q75 = k["recover_steps"]
            lines.append(f"| {row['area']} | {row['variant']} | {k['trajectories']} ({k['mean_jump_m']:.0f} m) | "
                         f"{fmt(k['median_steps_after_teleport'], 0)} | {fmt(k['tracking_at_teleport_percent'], 1, '%')} | "
                         f"{fmt(k['recovered_percent'], 1, '%')} | {fmt(k['recovered_of_tracking_percent'], 1, '%')} | "
                         + (f"{q50:.0f} [{q25:.0f}–{q75:.0f}]" if q50 is not None else "–")
                         + f" | {fmt(k['flag_held_after_teleport_steps_median'], 0)} |")
    sweep = summary.get("spread_sweep")
    if sweep:
        quart = sweep["spread_quartiles_m"]
        lines += ["", f"Particle spread (m, quartiles) on the steps below 95 m: "
                  f"{' / '.join(fmt(v, 0) for v in quart['below_95'] or [])}; at or above 95 m: "
                  f"{' / '.join(fmt(v, 0) for v in quart['above_95'] or [])} "
                  f"({sweep['trajectories']} trajectories, {sweep['steps']} steps). The filter's part of the flag "
                  "with other thresholds (cluster spread < T, cluster weight ≥ W and the likelihood monitor quiet; "
                  "the node's flag also waits for the monitor to settle and for its confidence check):", "",
                  "| T (m) | W | flag set | false confidence: trajectories | false confidence: steps | "
                  "flagged steps that are wrong | true confidence |", "|" + "---|" * 7]
        for segment, rows in {"": sweep["rows"], **sweep.get("segments", {})}.items():
            for r in rows:
                label = f"{r['threshold_m']}" + (f", {segment.replace('_', ' ')}" if segment else "")
                lines.append(f"| {label} | {r.get('min_weight', 0.0):g} | {fmt(r['flagged_steps_percent'], 1, '%')} | "
                             f"{fmt(r['false_trajectories_percent'], 1, '%')} | {fmt(r['false_steps_percent'], 2, '%')} | "
                             f"{fmt(r['flagged_wrong_percent'], 1, '%')} | {fmt(r['true_confidence_percent'], 1, '%')} |")
    return "\n".join(lines) + "\n"


def _save(figure, path: Path) -> None:
    """Atomically, as a 256-colour PNG (the figures go into the repository: keep them small)."""
    import io

    from PIL import Image

    buffer = io.BytesIO()
    figure.savefig(buffer, dpi=80, format="png")
    image = Image.open(buffer).convert("RGB").quantize(256, method=Image.Quantize.MEDIANCUT)
    with atomic_path(path) as tmp:
        image.save(tmp, format="PNG", optimize=True)


def plot_figures(config: dict, jobs: list[dict], out: Path) -> list[Path]:
    """The paper's Fig. 5: example trajectories over the map and their errors in time per area;
    convergence histogram; RMSE distributions; and the appearance variants side by side."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..sim.area import load_area

    results = {job["id"]: json.loads(Path(job["result"]).read_text()) for job in jobs if Path(job["result"]).is_file()}
    results = {k: v for k, v in results.items() if "error" not in v}
    written = []
    for area_config in config["areas"]:
        name = area_config["name"]
        base = [job for job in jobs if job["area"] == name and job["variant"] == "none" and job["id"] in results]
        if not base:
            continue
        area = load_area(base[0]["area_dir"])
        examples = base[:config["examples"]]
        figure, axes = plt.subplots(1, 3, figsize=(17, 5.2), gridspec_kw={"width_ratios": [1.15, 1, 1]})
        width_m, height_m = area.size_m
        t = area.transform
        axes[0].imshow(area.map[::12, ::12], extent=(0, width_m, -height_m, 0))
        colours = plt.cm.tab10(np.arange(len(examples)))
        for job, colour in zip(examples, colours):
            tracks = np.load(Path(job["result"]).with_suffix(".npz"))
            truth, estimate, vo = tracks["truth"], tracks["estimate"], tracks["vo"]
            axes[0].plot(truth[:, 0] - t.x0, truth[:, 1] - t.y0, "-", color="k", lw=1.2)
            axes[0].plot(vo[:, 0] - t.x0, vo[:, 1] - t.y0, ":", color=colour, lw=1.0)
            axes[0].plot(estimate[:, 0] - t.x0, estimate[:, 1] - t.y0, "-", color=colour, lw=1.0)
            steps = np.arange(len(truth))
            truth_d = {"x": truth[:, 0], "y": truth[:, 1], "yaw": truth[:, 2]}
            axes[1].plot(steps, position_errors(estimate, truth_d), color=colour, lw=0.9)
            axes[1].plot(steps, position_errors(vo, truth_d), ":", color=colour, lw=0.8)
            axes[2].plot(steps, yaw_errors_deg(estimate, truth_d), color=colour, lw=0.9)
        axes[0].plot([], [], "k-", label="ground truth (GT)")
        axes[0].plot([], [], "C0:", label="visual odometry alone (VO)")
        axes[0].plot([], [], "C0-", label="VO + embeddings (aerloc)")
        axes[0].set(xlim=(0, width_m), ylim=(-height_m, 0), xlabel="east (m)", ylabel="north (m)",
                    title=f"{name}: {len(examples)} example trajectories")
        axes[0].legend(loc="lower right", fontsize=7)
        axes[1].axhline(CONVERGED_M, color="grey", ls="--", lw=0.8)
        axes[1].set(yscale="log", ylim=(1, None), xlabel="step (1 s)", ylabel="localisation error (m)",
                    title="error (solid: aerloc, dotted: VO alone)")
        axes[2].set(xlabel="step (1 s)", ylabel="yaw error (°)", ylim=(0, 180), title="yaw error (aerloc)")
        figure.tight_layout()
        path = out / f"fig5_{name}.png"
        _save(figure, path)
        plt.close(figure)
        written.append(path)

    # Convergence histogram (Fig. 5g), RMSE distributions (Fig. 5h, 5i) and mean error in time, by area.
    figure, axes = plt.subplots(1, 4, figsize=(19, 4.4))
    bins = np.arange(0, 1050, 50)
    for k, area_config in enumerate(config["areas"]):
        name = area_config["name"]
        items = [results[job["id"]] for job in jobs if job["area"] == name and job["variant"] == "none" and job["id"] in results]
        if not items:
            continue
        steps = [r["converged_step"] for r in items if r["converged_step"] is not None]
        label = f"{name} ({len(steps)}/{len(items)})"
        # Values past the last bin are counted in it (so every trajectory shows).
        axes[0].hist(np.clip(steps, 0, bins[-1] - 1), bins=bins, histtype="step", lw=1.5, label=label, color=f"C{k}")
        rmse = [r["rmse_m"] for r in items if r["rmse_m"] is not None]
        rmse_bins = np.arange(0, 1025, 25)
        axes[1].hist(np.clip(rmse, 0, rmse_bins[-1] - 1), bins=rmse_bins, histtype="step", lw=1.5, label=name,
                     color=f"C{k}")
        yaw = [r["yaw_rmse_deg"] for r in items if r["yaw_rmse_deg"] is not None]
        yaw_bins = np.arange(0, 93, 3)
        axes[2].hist(np.clip(yaw, 0, yaw_bins[-1] - 1), bins=yaw_bins, histtype="step", lw=1.5, label=name, color=f"C{k}")
        curves = []
        for job in jobs:
            if job["area"] == name and job["variant"] == "none" and job["id"] in results:
                tracks = np.load(Path(job["result"]).with_suffix(".npz"))
                truth = {"x": tracks["truth"][:, 0], "y": tracks["truth"][:, 1]}
                curves.append(position_errors(tracks["estimate"], truth))
        longest = max(len(c) for c in curves)
        padded = np.full((len(curves), longest), np.nan)
        for i, c in enumerate(curves):
            padded[i, :len(c)] = c
        counts = np.sum(~np.isnan(padded), 0)
        mean = np.nanmean(padded[:, counts >= 10], 0)
        median = np.nanmedian(padded[:, counts >= 10], 0)
        axes[3].plot(np.arange(len(mean)), mean, color=f"C{k}", label=f"{name} mean")
        axes[3].plot(np.arange(len(median)), median, "--", color=f"C{k}", lw=1, label=f"{name} median")
    axes[0].axvline(200, color="grey", ls="--", lw=0.8)
    axes[0].set(xlabel="step of convergence (error < 95 m)", ylabel="trajectories", title="convergence (Fig. 5g; last bin: ≥ 1000)")
    axes[1].set(xlabel="position RMSE after convergence (m)", ylabel="trajectories", title="position RMSE (Fig. 5h; last bin: ≥ 1000 m)")
    axes[2].set(xlabel="yaw RMSE after convergence (°)", ylabel="trajectories", title="yaw RMSE (Fig. 5i; last bin: ≥ 90°)")
    axes[3].axhline(CONVERGED_M, color="grey", ls="--", lw=0.8)
    axes[3].set(yscale="log", xlabel="step (1 s)", ylabel="localisation error (m)",
                title="mean / median error per step (≥ 10 trajectories)")
    for ax in axes:
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    figure.tight_layout()
    path = out / "convergence_rmse.png"
    _save(figure, path)
    plt.close(figure)
    written.append(path)

    # Appearance variants: the same trajectories under each variant.
    summary = summarise_results(config, jobs)
    variant_rows = [row for row in summary["rows"] if row["variant"] != "none"]
    if variant_rows:
        figure, axes = plt.subplots(1, 3, figsize=(16, 4.2))
        labels = [f"{r['variant']}\n({r['trajectories']})" for r in variant_rows]
        x = np.arange(len(variant_rows))
        axes[0].bar(x - 0.2, [r["converged_percent"] or 0 for r in variant_rows], 0.4, label="converged")
        axes[0].bar(x + 0.2, [r["within_200_percent"] or 0 for r in variant_rows], 0.4, label="within 200 steps")
        axes[0].set(ylabel="% of trajectories", ylim=(0, 100), title=f"{variant_rows[0]['area']}: appearance variants")
        axes[1].bar(x, [100 * (r["embedding_top1_percent"] or 0) / 100 for r in variant_rows], color="C2")
        axes[1].set(ylabel="% of sampled frames", title="embedding: truth within the top 1% of grid entries")
        axes[2].bar(x - 0.2, [r["median_rmse_m"] or 0 for r in variant_rows], 0.4, label="position RMSE (m)", color="C3")
        axes[2].bar(x + 0.2, [r["median_yaw_rmse_deg"] or 0 for r in variant_rows], 0.4, label="yaw RMSE (°)", color="C4")
        axes[2].set(title="median RMSE after convergence")
        for ax in axes:
            ax.set_xticks(x, labels, fontsize=8)
            ax.grid(alpha=0.3, axis="y")
        axes[0].legend(fontsize=7)
        axes[2].legend(fontsize=7)
        figure.tight_layout()
        path = out / "variants.png"
        _save(figure, path)
        plt.close(figure)
        written.append(path)
    return written


def plot_variant_examples(config: dict, jobs: list[dict], out: Path) -> Path | None:
    """One camera frame of the first variant trajectory under every variant (what the node sees)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..sim.appearance import apply_variant
    from ..sim.area import load_area

    for area_config in config["areas"]:
        if not area_config["variants"]:
            continue
        area_dir = next(job["area_dir"] for job in jobs if job["area"] == area_config["name"])
        area = load_area(area_dir)
        height, width = area.aerial.shape[:2]
        window = np.s_[height // 2 - 300:height // 2 + 300, width // 2 - 300:width // 2 + 300]  # one tile's worth
        names = ["none", *area_config["variants"]]
        figure, axes = plt.subplots(1, len(names) + 1, figsize=(2.2 * (len(names) + 1), 2.6))
        for ax, name in zip(axes, names):
            operations = "none" if name == "none" else variant_operations(name, area_config["variants"][name])
            crop = apply_variant(area.aerial[window].copy(), operations, area.transform.gsd)
            ax.imshow(crop[::2, ::2])
            ax.set_title(name, fontsize=9)
            ax.axis("off")
        axes[-1].imshow(area.map[window][::2, ::2])
        axes[-1].set_title("map", fontsize=9)
        axes[-1].axis("off")
        figure.tight_layout()
        path = out / "variant_examples.png"
        _save(figure, path)
        plt.close(figure)
        return path
    return None


def report(config: dict, jobs: list[dict], out: Path, log=print) -> dict:
    summary = summarise_results(config, jobs)
    runs = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()] if (out / "runs.jsonl").is_file() else []
    summary["wall_s"] = round(sum(r["wall_s"] for r in runs), 1)  # over every invocation that ran trajectories
    summary["invocations"] = len(runs)
    done = [json.loads(Path(j["result"]).read_text()) for j in jobs if Path(j["result"]).is_file()]
    summary["trajectory_compute_s"] = round(sum(r.get("total_s", 0) for r in done), 1)
    summary["models"] = {name: file_hash(out / "models" / name)
                         for name in ("image.onnx", "map.onnx", "terrain.onnx", "detector.onnx")
                         if (out / "models" / name).is_file()}
    summary["node_sha256"] = file_hash(out / "bin" / "aerloc_node") if (out / "bin" / "aerloc_node").is_file() else None
    grids = sorted({job["grid"] for job in jobs})
    from ..grid.format import read_grid

    summary["grids"] = {}
    for g in grids:
        if Path(g).is_file():
            header = read_grid(g)
            summary["grids"][Path(g).name] = {"bytes": Path(g).stat().st_size, "spacing_m": header.spacing,
                                              "orientations": header.orientations,
                                              "nodes": [header.width, header.height]}
    figures = plot_figures(config, jobs, out)
    example = plot_variant_examples(config, jobs, out)
    if example:
        figures.append(example)
    summary["figures"] = [p.name for p in figures]
    write_text(out / "summary.json", json.dumps(summary, indent=1) + "\n")
    text = (f"# Evaluation `{config['name']}`: {summary['done']}/{summary['planned']} trajectories\n\n"
            f"Wall time {summary['wall_s'] / 60:.1f} min over {summary['invocations']} run(s), "
            f"{config['workers']} workers; {summary['trajectory_compute_s'] / 60:.1f} min of trajectory compute.\n\n"
            + markdown_table(summary) + "\n## Per stage\n\n" + stage_table(summary)
            + "\n## Confidence: the node's converged flag\n\n" + confidence_table(summary))
    write_text(out / "summary.md", text)
    log(text)
    return summary


def publish(out: Path, target: Path) -> None:
    target.mkdir(parents=True, exist_ok=True)
    summary = json.loads((out / "summary.json").read_text())
    for name in ["summary.json", "summary.md", "config.yaml", *summary["figures"]]:
        with atomic_path(target / name) as tmp:
            shutil.copyfile(out / name, tmp)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", required=True, type=Path, help="eval config (python/train/configs/eval/*.yaml)")
    parser.add_argument("--out", required=True, type=Path, help="output directory (resumable)")
    parser.add_argument("--workers", type=int, default=None, help="parallel trajectories (default: the config's)")
    parser.add_argument("--limit", type=int, default=None, help="only the first N trajectories of each area/variant")
    parser.add_argument("--areas", default=None, help="comma-separated subset of the config's areas (staged runs)")
    parser.add_argument("--report-only", action="store_true", help="summarise the finished trajectories, run nothing")
    parser.add_argument("--publish", type=Path, default=None, help="copy the table and figures here (e.g. docs/results)")
    parser.add_argument("--node", default=None, help="aerloc_node to snapshot (default: the config's node)")
    parser.add_argument("--node-args", default=None,
                        help="extra node flags appended to the config's, e.g. \"--recovery-alpha-slow 0.001\"")
    parser.add_argument("--no-progress", action="store_true")


def run(args) -> int:
    started = time.monotonic()
    try:
        if not args.config.is_file():
            raise ConfigError(f"no eval config: {args.config}")
        config = load_eval_config(args.config)
        if args.limit is not None:
            if args.limit < 1:
                raise ConfigError("--limit must be ≥ 1")
            for area in config["areas"]:
                area["trajectories"] = min(area["trajectories"], args.limit)
                area["variants"] = {k: (min(variant_count(v), args.limit) if not isinstance(v, dict)
                                        else {**v, "trajectories": min(variant_count(v), args.limit)})
                                    for k, v in area["variants"].items()}
        if args.node:
            config["node"] = str(Path(args.node).resolve())  # relative to the current directory
        if args.node_args:
            config["node_args"] = [*config["node_args"], *args.node_args.split()]
        if args.areas:
            wanted = args.areas.split(",")
            unknown = sorted(set(wanted) - {area["name"] for area in config["areas"]})
            if unknown:
                raise ConfigError(f"--areas: not in the config: {', '.join(unknown)}")
            config["areas"] = [area for area in config["areas"] if area["name"] in wanted]
        out = args.out.resolve()
        jobs = prepare(config, out, log=lambda m: print(m, file=sys.stderr))
        if not args.report_only:
            workers = args.workers or config["workers"]
            results = run_jobs(jobs, workers, progress=not args.no_progress)
            failures = [r for r in results if "error" in r]
            for failure in failures[:5]:
                print(f"flights: {failure['id']}: {failure['error']}", file=sys.stderr)
            # One line per invocation (the table's wall time), rewritten whole so a cut never leaves half a line.
            runs = out / "runs.jsonl"
            line = json.dumps({"finished_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                               "trajectories_run": len(results), "failed": len(failures), "workers": workers,
                               "wall_s": round(time.monotonic() - started, 1)})
            write_text(runs, (runs.read_text() if runs.is_file() else "") + line + "\n")
        report(config, jobs, out, log=lambda m: print(m))
        if args.publish:
            publish(out, args.publish)
    except (OSError, ValueError, KeyError, RuntimeError) as error:
        print(f"train.flights: {error}", file=sys.stderr)
        return 1
    return 0
