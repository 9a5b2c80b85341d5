"""The flights experiment's configuration: the eval config as loaded and checked
(:func:`load_eval_config`), its cameras, priors and variants, and the subsets a staged run flies
(:func:`select_variants`)."""
from __future__ import annotations

import copy
from pathlib import Path

import yaml

from ...core.config import REPO_ROOT
from ...sim.appearance import resolve
from ...sim.area import TILE_PX
from ...sim.pinhole import DISTORTION_NAMES, PinholeCamera
from ...sim.simulate import Teleport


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
    # The ideal nadir camera (the training crops' renderer), or a real one: {model: pinhole, ...}
    # (camera_config; a variant's own `camera` overrides it, e.g. configs/eval/cameras.yaml).
    "camera": {"footprint_m": 115.2, "image_px": 128},
    "length_km": [1.0, 7.0],
    "max_steps": 3000,
    "embedding_every": 10,
    "examples": 5,
    # Kidnapped aircraft (issue 8): {at_fraction: 0.5, distance_m: [2000, 3000]} makes every
    # trajectory of the config jump that far half way (train.sim.simulate.Teleport); null: none.
    "teleport": None,
    # The split every area's tiles come from: val for an evaluation; train for a tuning run, where
    # node defaults are chosen before they are checked on val (configs/eval/tune_*.yaml).
    "split": "val",
    "areas": [],
}


class ConfigError(ValueError):
    pass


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
    if config["split"] not in ("val", "train"):
        raise ConfigError(f"{path}: split is val (an evaluation) or train (a tuning run), not {config['split']!r}")
    names = set()
    for area in config["areas"]:
        if not isinstance(area, dict) or ("spec" in area) == ("dir" in area):
            raise ConfigError(f"{path}: every area needs either a spec (python -m train.area) or a dir (a built area)")
        unknown = sorted(set(area) - {"spec", "dir", "grid", "grid_spec", "name", "trajectories", "variants"})
        if unknown:
            raise ConfigError(f"{path}: unknown area keys {', '.join(unknown)}")
        area.setdefault("trajectories", 100)
        area.setdefault("variants", {})
        if "spec" in area:
            spec_path = resolve_path(area["spec"])
            if not spec_path.is_file():
                raise ConfigError(f"{path}: area spec not found: {spec_path}")
            spec = yaml.safe_load(spec_path.read_text())
            tiles, default_name = spec.get("tiles", []), spec.get("name")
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
        if "grid_spec" in area:
            if "spec" not in area:
                raise ConfigError(f"{path}: area {area['name']}: grid_spec goes with a spec, not a dir")
            tiles = [*tiles, *check_grid_spec(area, spec, path)]
        other_tiles = [tile for tile in tiles if not str(tile).startswith(config["split"] + "/")]
        if other_tiles:
            kind = "evaluation" if config["split"] == "val" else "tuning"
            raise ConfigError(f"area {area['name']}: {kind} areas take {config['split']} tiles only, not {other_tiles[0]}")
        if "grid" in area and not resolve_path(area["grid"]).is_file():
            raise ConfigError(f"area {area['name']}: grid not found: {resolve_path(area['grid'])}")
        if not isinstance(area["trajectories"], int) or area["trajectories"] < 0:
            raise ConfigError(f"area {area['name']}: trajectories must be a count ≥ 0")
        for variant, value in area["variants"].items():
            if variant == "none":
                raise ConfigError(f"area {area['name']}: 'none' is the base imagery, not a variant")
            if isinstance(value, dict) and "camera" in value:
                value["camera"] = camera_config(value["camera"], f"area {area['name']} variant {variant}")
            check_prior(value, f"area {area['name']} variant {variant}")
            check_heading(value, f"area {area['name']} variant {variant}")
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
    config["camera"] = camera_config(config["camera"], path)
    return config


def spec_extent(spec: dict) -> tuple[float, float, float, float]:
    """An area spec's ground: x0, y_bottom, x1, y0 in its CRS."""
    tile_m = TILE_PX * spec["gsd"]
    x0, y0 = spec["origin"]
    return x0, y0 - len(spec["tiles"]) // spec["columns"] * tile_m, x0 + spec["columns"] * tile_m, y0


def check_grid_spec(area: dict, flight: dict, path) -> list[str]:
    """An area's ``grid_spec``: the larger map (e.g. train.sim.distractors') whose grid the node gets
    while the aircraft flies the area's own spec, ``flight``. Same CRS and resolution, and all of
    the flight area inside it, or a ConfigError; its tiles, for the val-only check."""
    grid_path = resolve_path(area["grid_spec"])
    if not grid_path.is_file():
        raise ConfigError(f"{path}: grid_spec not found: {grid_path}")
    large = yaml.safe_load(grid_path.read_text())
    if (large["crs"], large["gsd"]) != (flight["crs"], flight["gsd"]):
        raise ConfigError(f"area {area['name']}: grid_spec {large['crs']} at {large['gsd']} m/px, the area "
                          f"{flight['crs']} at {flight['gsd']} m/px")
    (fx0, fy0, fx1, fy1), (gx0, gy0, gx1, gy1) = spec_extent(flight), spec_extent(large)
    if not (gx0 <= fx0 and gy0 <= fy0 and fx1 <= gx1 and fy1 <= gy1):
        raise ConfigError(f"area {area['name']}: the flight area is not inside grid_spec {grid_path.name}")
    return large["tiles"]


PINHOLE_REQUIRED = ("width", "height", "fov_deg", "altitude_m")
PINHOLE_DEFAULTS = {**{name: 0.0 for name in DISTORTION_NAMES}, "tilt_walk_deg": 0.0, "tilt_step_deg": None,
                    "attitude_input": True, "attitude_noise_deg": 0.0, "motion_blur_px": 0}


def camera_config(value, where) -> dict:
    """A camera section, complete. Either the ideal nadir camera, {footprint_m, image_px} (frames
    rendered like the training crops, metres per pixel stated), or a real camera rendered by
    train.sim.pinhole: {model: pinhole, width, height, fov_deg (across the width), altitude_m
    (above ground at the flight's altitude factor 1; the factor scales it), k1, k2, p1, p2, k3
    (OpenCV's distortion, default 0), tilt_walk_deg (roll and pitch random walks within ±this,
    default 0: level), tilt_step_deg (their step per frame, default a fifth of the bound),
    attitude_input (default true: attitude_t with the true roll, pitch and height, and the node
    derives the scale; false: no attitude_t and image_t states the nadir metres per pixel),
    attitude_noise_deg (noise of the reported roll and pitch), motion_blur_px}."""
    if not isinstance(value, dict):
        raise ConfigError(f"{where}: camera must be a mapping")
    if value.get("model", "ideal") == "ideal":
        camera = {key: item for key, item in value.items() if key != "model"}
        if set(camera) != {"footprint_m", "image_px"}:
            raise ConfigError(f"{where}: the ideal camera takes footprint_m and image_px, not {', '.join(sorted(camera))}")
        if not (camera["footprint_m"] > 0 and isinstance(camera["image_px"], int) and camera["image_px"] >= 16):
            raise ConfigError(f"{where}: camera footprint_m must be > 0 and image_px an integer ≥ 16")
        return camera
    if value["model"] != "pinhole":
        raise ConfigError(f"{where}: camera model must be ideal or pinhole, not {value['model']!r}")
    unknown = sorted(set(value) - {"model", *PINHOLE_REQUIRED, *PINHOLE_DEFAULTS})
    missing = [key for key in PINHOLE_REQUIRED if key not in value]
    if unknown or missing:
        raise ConfigError(f"{where}: pinhole camera: " + "; ".join(
            ([f"unknown keys {', '.join(unknown)}"] if unknown else []) + ([f"missing {', '.join(missing)}"] if missing else [])))
    camera = {"model": "pinhole", **PINHOLE_DEFAULTS, **value}
    if camera["tilt_step_deg"] is None:
        camera["tilt_step_deg"] = camera["tilt_walk_deg"] / 5
    try:
        pinhole_camera(camera)
    except (ValueError, TypeError) as error:
        raise ConfigError(f"{where}: {error}") from None
    numbers = {key: camera[key] for key in ("altitude_m", "tilt_walk_deg", "tilt_step_deg", "attitude_noise_deg")}
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in numbers.values()):
        raise ConfigError(f"{where}: pinhole camera: {', '.join(numbers)} must be numbers")
    if not (camera["altitude_m"] > 0 and 0 <= camera["tilt_walk_deg"] < 90 and camera["tilt_step_deg"] >= 0
            and camera["attitude_noise_deg"] >= 0):
        raise ConfigError(f"{where}: pinhole camera: altitude_m > 0, tilt_walk_deg in [0, 90), tilt_step_deg ≥ 0 "
                          "and attitude_noise_deg ≥ 0 required")
    if not isinstance(camera["attitude_input"], bool):
        raise ConfigError(f"{where}: pinhole camera: attitude_input must be true or false")
    if not (isinstance(camera["motion_blur_px"], int) and camera["motion_blur_px"] >= 0):
        raise ConfigError(f"{where}: pinhole camera: motion_blur_px must be an integer ≥ 0")
    return camera


def pinhole_camera(camera: dict) -> PinholeCamera:
    """The PinholeCamera of a complete pinhole camera section (ValueError when it is not one)."""
    return PinholeCamera.from_fov(camera["width"], camera["height"], camera["fov_deg"],
                                  tuple(float(camera[name]) for name in DISTORTION_NAMES))


def teleport_config(value, path) -> dict:
    """The config's teleport as {at_fraction, distance_m: [lo, hi]} (defaults: train.sim.simulate.Teleport)."""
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
    """The variant's appearance operations; a variant that only changes the camera or starts from a
    prior sees the base imagery."""
    if isinstance(value, dict):
        return value.get("operations", "none" if {"camera", "prior_radius_m", "heading_sigma_deg"} & set(value) else name)
    return name


def check_prior(value, where: str) -> None:
    """A variant's prior_radius_m (0, 100 km] and optional prior_yaw_sigma_deg (0, 180], or a ConfigError."""
    if not isinstance(value, dict):
        return
    radius, sigma = value.get("prior_radius_m"), value.get("prior_yaw_sigma_deg")
    if radius is not None and not (isinstance(radius, (int, float)) and 0 < radius <= 1e5):
        raise ConfigError(f"{where}: prior_radius_m must be in (0, 100000] m")
    if sigma is not None and (radius is None or not (isinstance(sigma, (int, float)) and 0 < sigma <= 180)):
        raise ConfigError(f"{where}: prior_yaw_sigma_deg must be in (0, 180] and go with a prior_radius_m")


def check_heading(value, where: str) -> None:
    """A variant's heading_sigma_deg in (0, 90], or a ConfigError."""
    sigma = value.get("heading_sigma_deg") if isinstance(value, dict) else None
    if sigma is not None and not (isinstance(sigma, (int, float)) and 0 < sigma <= 90):
        raise ConfigError(f"{where}: heading_sigma_deg must be in (0, 90]")


def variant_heading(value) -> dict | None:
    """The variant's heading input, {sigma_deg}: the log carries an aerloc.heading_t before every
    frame, the true heading off by a bias drawn once per flight and noise drawn per frame, each
    N(0, σ/√2), stating σ (worker.heading_track); None: no heading input."""
    if not isinstance(value, dict) or "heading_sigma_deg" not in value:
        return None
    return {"sigma_deg": value["heading_sigma_deg"]}


def variant_prior(value) -> dict | None:
    """The variant's prior, {radius_m, yaw_sigma_deg}: the node starts from a disc of that radius
    around a point drawn so that the truth is uniform in it, and with a heading of that
    uncertainty when yaw_sigma_deg is not None (worker.prior_argument); None: global."""
    if not isinstance(value, dict) or "prior_radius_m" not in value:
        return None
    return {"radius_m": value["prior_radius_m"], "yaw_sigma_deg": value.get("prior_yaw_sigma_deg")}


def variant_camera(config: dict, value) -> dict:
    return value["camera"] if isinstance(value, dict) and "camera" in value else config["camera"]


def select_variants(config: dict, names: list[str]) -> None:
    """Keeps only the named variants of every area, in place (staged runs); "none" names the base
    imagery, which is otherwise left out. A name that no area has is a ConfigError."""
    known = {"none"} | {name for area in config["areas"] for name in area["variants"]}
    unknown = sorted(set(names) - known)
    if unknown:
        raise ConfigError(f"--variants: not in the config: {', '.join(unknown)} (it has {', '.join(sorted(known))})")
    for area in config["areas"]:
        area["variants"] = {name: value for name, value in area["variants"].items() if name in names}
        if "none" not in names:
            area["trajectories"] = 0
