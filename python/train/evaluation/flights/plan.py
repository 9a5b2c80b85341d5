"""The flights experiment's plan: the trajectories an eval config (config.py) asks for
(:func:`plan`: deterministic seeds and lengths), and what they run on, built once and cached:
areas, grids, terrain maps, and the snapshot of the models and the node (:func:`prepare`)."""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import time
import zlib
from pathlib import Path

import numpy as np
import yaml

from ...core.atomic import atomic_path, write_text
from ...core.config import REPO_ROOT, data_root
from ...grid import build as grid_build
from ...sim.area import write_area
from ...terrain.classes import decoding_sha256
from .config import resolve_path, variant_camera, variant_count, variant_heading, variant_operations, variant_prior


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
        base.append((area["name"], "none", "none", config["camera"], None, None, area["trajectories"]))
        variants += [(area["name"], name, variant_operations(name, value), variant_camera(config, value),
                      variant_prior(value), variant_heading(value), variant_count(value))
                     for name, value in area["variants"].items()]
    jobs = []
    for groups in (base, variants):
        longest = max((count for *_, count in groups), default=0)
        for start in range(0, longest, chunk):
            for area, variant, operations, camera, prior, heading, count in groups:
                for index in range(start, min(start + chunk, count)):
                    seed = trajectory_seed(config["seed"], area, index)
                    length_m = 1000 * float(np.random.default_rng(seed).uniform(lo, hi))
                    jobs.append({"area": area, "variant": variant, "operations": operations, "camera": camera,
                                 "prior": prior, "heading": heading, "index": index, "seed": seed,
                                 "length_m": round(length_m, 1),
                                 "id": f"{area}__{variant}__{index:03d}"})
    return jobs


def file_hash(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def snapshot_models(config: dict, out: Path) -> Path:
    """OUT/models: the models of the first run (resumed runs keep them). A resumed run whose
    config now names other networks is refused: it would mix, or pass off, the old models'
    trajectories as the new ones'."""
    target = out / "models"
    source = resolve_path(config["models"])
    if (target / "map.onnx").is_file() and (target / "image.onnx").is_file():
        for name in ("image.onnx", "map.onnx"):
            if (source / name).is_file() and file_hash(source / name) != file_hash(target / name):
                raise ValueError(f"{out} is a run of other models ({source / name} differs from the run's "
                                 f"snapshot): give a new --out, or delete {out} to start again")
        return target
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
    names = {"spacing": "DEFAULT_SPACING_M", "orientations": "DEFAULT_ORIENTATIONS", "dtype": "DEFAULT_DTYPE"}
    values = {key: (grid_args or {}).get(key, getattr(grid_build, name, None)) for key, name in names.items()}
    arguments = [item for key, value in (grid_args or {}).items() for item in (f"--{key}", str(value))]
    if None in values.values():
        return "default" + "".join(arguments).replace("--", "-"), arguments
    return f"{float(values['spacing']):g}m-{values['orientations']}-{values['dtype']}", arguments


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
        if "grid_spec" in area:  # the grid of a larger map around the flight area
            grid_name = yaml.safe_load(resolve_path(area["grid_spec"]).read_text())["name"]
            grid_area = {"spec": area["grid_spec"], "name": grid_name}
            grid = ensure_grid(config, grid_area, ensure_area(config, grid_area, log), models, log)
        else:
            grid = ensure_grid(config, area, area_dir, models, log)
        paths[area["name"]] = (area_dir, grid)
        terrain_args[area["name"]] = ["--terrain-map", str(ensure_terrain_map(config, area, area_dir, log)),
                                      "--terrain-model", str(models / "terrain.onnx"),
                                      "--detector-model", str(models / "detector.onnx")] if config["terrain_map"] else []
    (out / "trajectories").mkdir(exist_ok=True)
    jobs = plan(config)
    for job in jobs:
        area_dir, grid = paths[job["area"]]
        job.update(area_dir=str(area_dir), grid=str(grid), model=str(models / "image.onnx"), node=str(node),
                   node_args=[str(a) for a in config["node_args"]] + terrain_args[job["area"]], max_steps=config["max_steps"],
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
    # Results from before cameras were recorded were all flown with the config's camera.
    return (result.get("seed") == job["seed"] and result.get("length_m") == job["length_m"]
            and result.get("teleport") == job.get("teleport") and result.get("camera", job["camera"]) == job["camera"]
            and all((result.get("prior") or {}).get(key) == (job.get("prior") or {}).get(key)
                    for key in ("radius_m", "yaw_sigma_deg"))
            and (result.get("heading") or {}).get("sigma_deg") == (job.get("heading") or {}).get("sigma_deg")
            and "error" not in result)
