"""One trajectory of the flights experiment, in a worker process: simulate → LCM log →
aerloc_node offline → metrics and tracks (:func:`run_trajectory`), and the pool that runs them
(:func:`run_jobs`). Beside the node's output, the image branch's rank of the truth on the grid
(:func:`embedding_diagnostic`)."""
from __future__ import annotations

import json
import math
import shutil
import subprocess
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import replace
from pathlib import Path

import lcm
import numpy as np
import onnxruntime
import torch
from PIL import Image
from tqdm import tqdm

from ...core.atomic import atomic_path, write_text
from ...core.geometry import wrap_angle
from ...grid.format import read_grid
from ...sim.appearance import apply_variant, resolve
from ...sim.area import load_area
from ...sim.pinhole import attitude_walk, rectify_to_nadir, render_pinhole, write_calibration
from ...sim.simulate import (FlightParameters, Teleport, render_camera, simulate_flight, step_utimes,
                             write_image_log)
from ..metrics import (CONVERGED_M, confidence_metrics, dead_reckoning, estimate_track, position_errors,
                       recovery_metrics, trajectory_metrics)
from .config import pinhole_camera
from .plan import finished


_CACHE: dict = {}


def _area_for(job: dict):
    """The (variant) area, its aerial raster and grid, cached per worker process (keyed by the
    imagery's operations: the camera variants of an area share its base imagery)."""
    key = (job["area_dir"], json.dumps(job["operations"], sort_keys=True))
    if _CACHE.get("key") != key:
        _CACHE.clear()
        area = load_area(job["area_dir"])
        if resolve(job["operations"]):
            area = replace(area, aerial=apply_variant(area.aerial, job["operations"], area.transform.gsd))
        _CACHE.update(key=key, area=area, raster=area.raster("aerial"))
    if _CACHE.get("grid_path") != job["grid"]:
        grid = read_grid(job["grid"])
        flat = grid.descriptors.reshape(-1, grid.dim).astype(np.float32)
        _CACHE.update(grid_path=job["grid"], grid=grid, grid_flat=flat)
    return _CACHE["area"], _CACHE["raster"], _CACHE["grid"], _CACHE["grid_flat"]


def _image_session(model: str):
    if _CACHE.get("session_path") != model:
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
    height, width = frame.shape[:2]
    side = min(height, width)
    if metres_per_pixel > 0 and math.isfinite(metres_per_pixel):
        side = min(side, footprint_m / metres_per_pixel)
    side = max(1, int(math.floor(side + 0.5)))  # std::lround
    top, left = (height - side) // 2, (width - side) // 2
    return np.asarray(Image.fromarray(frame[top:top + side, left:left + side]).resize((size, size), Image.BOX))


def diagnostic_every(job: dict) -> int:
    """The embedding diagnostic's frame interval for a job (0: none). A pinhole camera without
    attitude input has none: the node rectifies its frames with the attitude it estimates from
    them (--visual-attitude), which the harness does not see, and a diagnostic of the frame
    rectified as if level would describe another view than the node's."""
    camera = job["camera"]
    if camera.get("model") == "pinhole" and not camera["attitude_input"]:
        return 0
    return job["embedding_every"]


def frame_descriptors(frames: np.ndarray, steps: np.ndarray, metres_per_pixel: np.ndarray, grid,
                      model: str) -> np.ndarray:
    """The image branch's descriptors of ``frames[steps]``, each cut as the node cuts it
    (:func:`node_view`)."""
    session = _image_session(model)
    images = np.stack([node_view(frames[s], float(metres_per_pixel[s]), grid.footprint_m, grid.input_px)
                       for s in steps])
    inputs = images.astype(np.float32).transpose(0, 3, 1, 2)
    return np.concatenate([session.run(None, {session.get_inputs()[0].name: inputs[i:i + 64]})[0]
                           for i in range(0, len(inputs), 64)])


def grid_rank(descriptor: np.ndarray, grid_flat: np.ndarray, distance: float) -> float:
    """The share of all grid entries (nodes × orientations) nearer to ``descriptor`` than ``distance``."""
    return float(np.mean(np.linalg.norm(grid_flat - descriptor, axis=1) < distance))


def embedding_diagnostic(frames: np.ndarray, flight, grid, grid_flat: np.ndarray, model: str, every: int,
                         metres_per_pixel: np.ndarray) -> dict:
    """How well the image branch finds the true place on this area's grid, every ``every`` frames.

    Each frame is cut as the node cuts it (:func:`node_view`).
    rank = share of all grid entries (nodes × orientations) nearer to the image descriptor than
    the truth's interpolated descriptor."""
    if every <= 0:
        return {}
    steps = np.arange(0, len(frames), every)
    descriptors = frame_descriptors(frames, steps, metres_per_pixel, grid, model)
    kept, true_d, ranks = [], [], []
    for descriptor, step in zip(descriptors, steps):
        truth = grid.interpolate(flight.x[step], flight.y[step], flight.yaw[step])
        if truth is None:  # off the grid: no truth to rank
            continue
        d_true = float(np.linalg.norm(descriptor - truth))
        kept.append(int(step))
        true_d.append(d_true)
        ranks.append(grid_rank(descriptor, grid_flat, d_true))
    return {"embedding_steps": kept, "embedding_rank": ranks, "embedding_true_distance": true_d}


# The node's working frame (--working-px, default 128) spans the model's footprint: what the
# embedding diagnostic rectifies a pinhole frame to.
WORKING_PX = 128


class PinholeFlight:
    """A flight seen by the config's pinhole camera (train.sim.pinhole): the frames (rendered one
    at a time by :meth:`frames`: a large camera's flight does not fit in memory), what image_t
    states of their scale, the attitude_t the node receives, and the node's working view of every
    frame (for the embedding diagnostic, filled as the frames are rendered)."""

    def __init__(self, area, flight, camera: dict, seed: int, footprint_m: float):
        self.area, self.flight, self.section = area, flight, camera
        self.camera = pinhole_camera(camera)
        self.altitude = camera["altitude_m"] * flight.scale
        # Streams of their own: the flight is the one the same seed flies with the ideal camera.
        self.roll, self.pitch = attitude_walk(len(flight), camera["tilt_walk_deg"], camera["tilt_step_deg"],
                                              np.random.default_rng([seed, 2]))
        noise = np.radians(camera["attitude_noise_deg"]) * np.random.default_rng([seed, 3]).standard_normal((2, len(flight)))
        self.reported_roll, self.reported_pitch = self.roll + noise[0], self.pitch + noise[1]
        self.nadir_mpp = self.altitude / self.camera.focal_px
        # With attitude input the node derives the scale from the height (image_t's 0: unknown);
        # without it, the camera driver states the nadir scale and the node takes the frame as level.
        self.stated_mpp = np.zeros(len(flight)) if camera["attitude_input"] else self.nadir_mpp
        self.attitudes = (list(zip(self.reported_roll, self.reported_pitch, self.altitude))
                          if camera["attitude_input"] else None)
        self.working_mpp = footprint_m / WORKING_PX
        self.views: list[np.ndarray] = []

    def frames(self):
        flight, camera, level = self.flight, self.camera, not self.section["attitude_input"]
        for step in range(len(flight)):
            frame = render_pinhole(self.area.aerial, self.area.transform, camera, float(flight.x[step]),
                                   float(flight.y[step]), float(flight.yaw[step]), float(self.altitude[step]),
                                   float(self.roll[step]), float(self.pitch[step]), self.section["motion_blur_px"])
            roll, pitch = (0.0, 0.0) if level else (self.reported_roll[step], self.reported_pitch[step])
            self.views.append(rectify_to_nadir(frame, camera, roll, pitch, float(self.nadir_mpp[step]), WORKING_PX,
                                               self.working_mpp))
            yield frame


def read_node_log(path: Path) -> dict:
    # Imported here: the generated LCM code exists only after a build (train.runtime.messages).
    from ...runtime.messages import aerloc

    types = {"AERLOC_POSE": aerloc.pose_t, "AERLOC_ODOMETRY": aerloc.odometry_t, "AERLOC_STATUS": aerloc.status_t}
    out = {channel: {} for channel in types}
    for event in lcm.EventLog(str(path), "r"):
        if event.channel in types:
            message = types[event.channel].decode(event.data)
            out[event.channel][int(message.utime)] = message
    return out


def prior_argument(area, flight, prior: dict, seed: int) -> tuple[str, dict]:
    """The node's --prior LAT,LON,RADIUS_M[,YAW_DEG,YAW_SIGMA_DEG] for a flight: a disc of
    ``prior["radius_m"]`` whose centre is drawn (its own seeded stream) so that the flight's start
    is uniform over the disc, as where a last fix of that uncertainty may have put it; with
    ``yaw_sigma_deg``, a heading off the true one by a draw of N(0, σ). Also what was drawn, for
    the result."""
    from rasterio.warp import transform

    rng = np.random.default_rng([seed, 2])
    radius_m, sigma = prior["radius_m"], prior.get("yaw_sigma_deg")
    distance, bearing = radius_m * math.sqrt(rng.uniform()), rng.uniform(0, 2 * math.pi)
    x, y = flight.x[0] + distance * math.cos(bearing), flight.y[0] + distance * math.sin(bearing)
    lon, lat = transform(area.crs, "EPSG:4326", [x], [y])
    text = f"{lat[0]:.8f},{lon[0]:.8f},{radius_m:g}"
    drawn = {"radius_m": radius_m, "offset_m": round(distance, 1)}
    if sigma is not None:
        error = float(rng.normal(0, sigma))
        text += f",{math.degrees(flight.yaw[0]) + error:.3f},{sigma:g}"
        drawn.update(yaw_sigma_deg=sigma, yaw_error_deg=round(error, 2))
    return text, drawn


def heading_track(flight, heading: dict, seed: int) -> tuple[list[tuple[float, float]], dict]:
    """The autopilot's heading_t per frame for a flight (config.variant_heading): the true yaw off
    by a bias drawn once (a compass's calibration and interference) and white noise per frame,
    each N(0, σ/√2) from a stream of their own, stating σ. Also what was drawn, for the result."""
    rng = np.random.default_rng([seed, 4])
    sigma = math.radians(heading["sigma_deg"])
    bias = float(rng.normal(0.0, sigma / math.sqrt(2)))
    noise = rng.normal(0.0, sigma / math.sqrt(2), len(flight.yaw))
    yaws = [(float(wrap_angle(yaw + bias + n)), sigma) for yaw, n in zip(flight.yaw, noise)]
    return yaws, {"sigma_deg": heading["sigma_deg"], "bias_deg": round(math.degrees(bias), 2)}


def run_trajectory(job: dict) -> dict:
    """simulate → LCM log → aerloc_node offline → metrics, for one trajectory; writes
    RESULT.json and RESULT.npz atomically and returns the metrics."""
    started = time.monotonic()
    area, raster, grid, grid_flat = _area_for(job)
    teleport = job.get("teleport")
    flight = simulate_flight(
        area, job["max_steps"], np.random.default_rng(job["seed"]), FlightParameters(), distance_m=job["length_m"],
        teleport=Teleport(teleport["at_fraction"], *teleport["distance_m"]) if teleport else None,
        # Its own stream: before the jump the flight is the one the same seed flies without it.
        teleport_rng=np.random.default_rng([job["seed"], 1]) if teleport else None)
    camera = job["camera"]
    utimes = step_utimes(len(flight))
    truth = {"utime": np.array(utimes, dtype=np.int64), "x": flight.x, "y": flight.y, "yaw": flight.yaw}
    result = {key: job[key] for key in ("id", "area", "variant", "index", "seed", "length_m", "camera")}
    result["teleport"] = teleport
    headings = None
    if job.get("heading"):
        headings, result["heading"] = heading_track(flight, job["heading"], job["seed"])
    with tempfile.TemporaryDirectory(prefix="aerloc_flight_", dir=job.get("work_dir")) as work:
        log_in, log_out = Path(work) / "in.lcmlog", Path(work) / "out.lcmlog"
        camera_args = []
        if camera.get("model") == "pinhole":
            pinhole = PinholeFlight(area, flight, camera, job["seed"], grid.footprint_m)
            write_image_log(log_in, pinhole.frames(), utimes, pinhole.stated_mpp, attitudes=pinhole.attitudes,
                            headings=headings)
            write_calibration(Path(work) / "camera.yaml", pinhole.camera)
            camera_args = ["--camera", str(Path(work) / "camera.yaml")]
            # The diagnostic sees what the node's image branch sees: the rectified working frame.
            frames, mpp = np.stack(pinhole.views), np.full(len(flight), pinhole.working_mpp)
        else:
            frames = render_camera(area, flight, camera["footprint_m"], camera["image_px"], raster=raster)
            mpp = camera["footprint_m"] * flight.scale / camera["image_px"]
            write_image_log(log_in, frames, utimes, mpp, headings=headings)
        render_s = time.monotonic() - started
        prior_args = []
        if job.get("prior"):
            prior, result["prior"] = prior_argument(area, flight, job["prior"], job["seed"])
            prior_args = ["--prior", prior]
        command = [job["node"], "--grid", job["grid"], "--model", job["model"], "--log-in", str(log_in),
                   "--log-out", str(log_out), "--seed", str(job["seed"] % 2_000_000_000), *camera_args,
                   *prior_args, *job["node_args"]]
        node_start = time.monotonic()
        process = subprocess.run(command, capture_output=True, text=True)
        node_s = time.monotonic() - node_start
        if process.returncode != 0:
            result["error"] = f"aerloc_node exit {process.returncode}: " + " | ".join(process.stderr.strip().splitlines()[-2:])
            messages = None
        else:
            messages = read_node_log(log_out)
            if job.get("output_log"):  # the node's whole output kept (bench/truth_share.py reads its particles)
                shutil.copy(log_out, job["output_log"])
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
        # How well the camera matches the map at the estimate (calibrated LLR, running mean; NaN: unknown).
        estimate_llr = np.array([float(statuses[u].estimate_log_ratio)
                                 if u in statuses and statuses[u].estimate_log_ratio_known else np.nan for u in utimes])
        # odometry_t is published for each frame after the first: valid, and RANSAC's inliers.
        odometry_valid = np.array([bool(odometry[u].valid) if u in odometry else False for u in utimes])
        odometry_inliers = np.array([int(odometry[u].inliers) if u in odometry else 0 for u in utimes])
        errors = position_errors(estimate, truth)
        result.update({
            "poses_received": len(poses),
            "mean_step_ms": float(status.mean_step_ms) if status is not None else None,
            "odometry_failures": int(status.odometry_failures) if status is not None else None,
            # A real camera's frames (--camera): not rectified (too tilted, footprint outside), no attitude.
            "images_unrectifiable": int(status.images_unrectifiable) if status is not None else None,
            "attitude_missing": int(status.attitude_missing) if status is not None else None,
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
        diagnostic = embedding_diagnostic(frames, flight, grid, grid_flat, job["model"], diagnostic_every(job),
                                          np.broadcast_to(mpp, len(flight)))
        ranks = diagnostic.get("embedding_rank", [])
        result["embedding_median_rank"] = float(np.median(ranks)) if ranks else None
        result["embedding_top1_percent"] = float(np.mean(np.array(ranks) < 0.01)) if ranks else None
        tracks = {"truth": np.stack([flight.x, flight.y, flight.yaw], 1), "estimate": estimate, "vo": vo,
                  "scale": flight.scale, "node_converged": flags, "spread": spread, "cluster_weight": cluster_weight,
                  "recovering": recovering,
                  "injected": injected, "lost_probability": lost, "estimate_log_ratio": estimate_llr,
                  "odometry_valid": odometry_valid, "odometry_inliers": odometry_inliers,
                  "embedding_steps": np.array(diagnostic.get("embedding_steps", []), dtype=np.int64),
                  "embedding_rank": np.array(ranks)}
        with atomic_path(Path(job["result"]).with_suffix(".npz")) as tmp:
            np.savez_compressed(tmp, **tracks)
    result.update(render_s=round(render_s, 2), node_s=round(node_s, 2), total_s=round(time.monotonic() - started, 2))
    write_text(job["result"], json.dumps(result, indent=1) + "\n")
    return result


def _worker_init() -> None:
    torch.set_num_threads(1)  # one core per worker: the node runs beside it


def run_jobs(jobs: list[dict], workers: int, progress: bool = True) -> list[dict]:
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
