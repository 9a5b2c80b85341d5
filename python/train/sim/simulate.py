"""Simulated flights over an area (paper 1, §V.C): a nadir camera over the aerial mosaic.

    python -m train.simulate --area demo --steps 200 --seed 0 --rate 10 --truth out/truth.csv   # live
    python -m train.simulate --area demo --distance 4000 --seed 0 --truth t.csv --log-out f.lcmlog  # offline

The aircraft flies parallel to the ground with 1 s steps: initial speed N(5, 1) m/s, an
acceleration command N(0, 0.33) m/s² and a turn command N(0, 5°) at each step, speed kept within
bounds; altitude changes are simulated by scaling the camera footprint. The paper's text lost
the exact bounds in conversion: the values below are our choice (FlightParameters). A flight
lasts --steps steps or, with --distance, until it has flown that many metres. Images go out over
LCM as aerloc.image_t at a fixed rate, or with --log-out into an LCM log (lcm-logger's format)
that `aerloc_node --log-in` reads offline; the ground truth goes to a CSV file.

A kidnapped-aircraft flight (issue 8, `Teleport`) jumps half way: the true position moves by
kilometres in a random direction, the camera frames follow it, and nothing else says so (the
node's odometry sees two unrelated frames).
"""
from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import lcm
import numpy as np
import torch

from ..core.atomic import atomic_path
from ..core.geometry import render_views, wrap_angle
from .appearance import apply_variant
from .area import Area, load_area


START_UTIME = 1_700_000_000_000_000  # µs: the first frame's timestamp


@dataclass(frozen=True)
class FlightParameters:
    step_s: float = 1.0  # paper: 1 s between updates
    speed_mean: float = 5.0  # m/s, initial speed ~ N(5, 1) (paper)
    speed_std: float = 1.0
    acceleration_std: float = 0.33  # m/s² per step (paper)
    turn_std_deg: float = 5.0  # turn command per step
    speed_min: float = 2.0  # m/s; the paper bounds the speed, the numbers were lost
    speed_max: float = 10.0
    scale_min: float = 0.8  # altitude factor of the footprint, inside the training range 0.707–1.414
    scale_max: float = 1.25
    scale_step_std: float = 0.01
    max_turn_deg: float = 20.0  # turn rate when steering back from the area's edge
    margin_m: float = 150.0  # keep the camera footprint (rotated, scaled) inside the mosaic


@dataclass(frozen=True)
class Teleport:
    """A kidnapped aircraft: once ``at_fraction`` of the flight is flown (of ``distance_m`` or of
    the steps), the position jumps by a distance ~ U(distance_min_m, distance_max_m) in a uniform
    random direction, to a point inside the area's margin (heading, speed and altitude carry on)."""
    at_fraction: float = 0.5
    distance_min_m: float = 2000.0
    distance_max_m: float = 3000.0
    max_draws: int = 1000  # direction/distance draws before giving up (the area is too small)


@dataclass
class Flight:
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    scale: np.ndarray
    teleport_step: int | None = None  # index of the first pose after the jump
    teleport_m: float | None = None  # length of the jump

    def __len__(self) -> int:
        return len(self.x)


def simulate_flight(area: Area, steps: int, rng: np.random.Generator,
                    params: FlightParameters = FlightParameters(), distance_m: float | None = None,
                    teleport: Teleport | None = None, teleport_rng: np.random.Generator | None = None) -> Flight:
    """Newtonian kinematics in the map frame, steering back towards the centre near the edges.

    ``steps`` poses, or with ``distance_m`` as many as it takes to fly that far (``steps`` is
    then a cap). With ``teleport``, the jump is drawn from ``teleport_rng`` (required), so that
    ``rng`` draws exactly what it draws without a jump: before the jump the flight is the one the
    same seed flies without it."""
    width_m, height_m = area.size_m
    x_min, x_max = area.transform.x0 + params.margin_m, area.transform.x0 + width_m - params.margin_m
    y_min, y_max = area.transform.y0 - height_m + params.margin_m, area.transform.y0 - params.margin_m
    if x_min >= x_max or y_min >= y_max:
        raise ValueError(f"area of {width_m:.0f}×{height_m:.0f} m is too small for a {params.margin_m} m margin")
    centre = ((x_min + x_max) / 2, (y_min + y_max) / 2)
    x, y = rng.uniform(x_min, x_max), rng.uniform(y_min, y_max)
    yaw = rng.uniform(-math.pi, math.pi)
    speed = float(np.clip(rng.normal(params.speed_mean, params.speed_std), params.speed_min, params.speed_max))
    scale = rng.uniform(params.scale_min, params.scale_max)
    if teleport is not None and teleport_rng is None:
        raise ValueError("a teleport needs its own teleport_rng")
    jump_at = None if teleport is None else teleport.at_fraction * (distance_m if distance_m is not None else steps)
    teleport_step = teleport_m = None
    poses = []
    flown = 0.0
    for step in range(steps):
        if jump_at is not None and teleport_step is None and (flown if distance_m is not None else step) >= jump_at:
            x, y, teleport_m = _jump(x, y, (x_min, x_max, y_min, y_max), teleport, teleport_rng)
            teleport_step = step
        poses.append((x, y, yaw, scale))
        if distance_m is not None and flown >= distance_m:
            break
        speed = float(np.clip(speed + rng.normal(0, params.acceleration_std) * params.step_s,
                              params.speed_min, params.speed_max))
        turn = math.radians(rng.normal(0, params.turn_std_deg))
        ahead = (x + 3 * speed * math.cos(yaw), y + 3 * speed * math.sin(yaw))
        if not (x_min < ahead[0] < x_max and y_min < ahead[1] < y_max):
            # Near the edge: turn towards the centre at a bounded rate instead of the random command.
            towards = math.atan2(centre[1] - y, centre[0] - x)
            limit = math.radians(params.max_turn_deg)
            turn = float(np.clip(wrap_angle(towards - yaw), -limit, limit))
        yaw = wrap_angle(yaw + turn)
        x += speed * params.step_s * math.cos(yaw)
        y += speed * params.step_s * math.sin(yaw)
        flown += speed * params.step_s
        scale = float(np.clip(scale + rng.normal(0, params.scale_step_std), params.scale_min, params.scale_max))
    return Flight(*(np.array(values) for values in zip(*poses)), teleport_step=teleport_step, teleport_m=teleport_m)


def _jump(x: float, y: float, box, teleport: Teleport, rng: np.random.Generator) -> tuple[float, float, float]:
    """A point at U(min, max) metres from (x, y) in a uniform direction, inside ``box``
    (x_min, x_max, y_min, y_max): rejection sampling."""
    x_min, x_max, y_min, y_max = box
    for _ in range(teleport.max_draws):
        direction = rng.uniform(-math.pi, math.pi)
        length = rng.uniform(teleport.distance_min_m, teleport.distance_max_m)
        nx, ny = x + length * math.cos(direction), y + length * math.sin(direction)
        if x_min < nx < x_max and y_min < ny < y_max:
            return nx, ny, length
    raise ValueError(f"no teleport of {teleport.distance_min_m:g}–{teleport.distance_max_m:g} m stays inside "
                     f"the area from ({x:.0f}, {y:.0f})")


def render_camera(area: Area, flight: Flight, footprint_m: float, image_px: int, raster=None) -> np.ndarray:
    """The nadir camera's frames: N×S×S×3 uint8 RGB, footprint scaled by the altitude factor.
    ``raster``: the aerial mosaic as (tensor, transform) from ``area.raster("aerial")``, when the
    caller renders many flights from one area."""
    raster, transform = raster if raster is not None else area.raster("aerial")
    frames = []
    for start in range(0, len(flight), 64):
        window = slice(start, start + 64)
        views = render_views(raster, transform, flight.x[window], flight.y[window], flight.yaw[window],
                             footprint_m * flight.scale[window], image_px)
        frames.append(views.round().clamp(0, 255).to(torch.uint8).permute(0, 2, 3, 1).numpy())
    return np.concatenate(frames)


def write_truth(path: Path, utimes, flight: Flight, metres_per_pixel) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["utime", "x", "y", "yaw", "scale", "metres_per_pixel"])
        for row in zip(utimes, flight.x, flight.y, flight.yaw, flight.scale, metres_per_pixel):
            writer.writerow([row[0]] + [f"{v:.6f}" for v in row[1:]])


def read_truth(path: Path) -> dict[str, np.ndarray]:
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return {key: np.array([float(row[key]) for row in rows]) for key in rows[0]}


def step_utimes(count: int, start_utime: int = START_UTIME) -> list[int]:
    return [start_utime + int(step * FlightParameters.step_s * 1e6) for step in range(count)]


def write_image_log(path: Path, frames, utimes, metres_per_pixel, channel: str = "AERLOC_IMAGE",
                    attitudes=None, attitude_channel: str = "AERLOC_ATTITUDE", headings=None,
                    heading_channel: str = "AERLOC_HEADING") -> None:
    """The camera frames as an LCM log of aerloc.image_t (event timestamps = image utimes),
    written to a temporary name and renamed when complete. ``frames`` may be an iterator (a
    large camera's flight does not fit in memory at once). ``attitudes``: (roll, pitch,
    altitude above ground) per frame, written as an aerloc.attitude_t of the frame's utime just
    before it (the node takes the newest attitude at most as old as the frame); ``headings``:
    (yaw, yaw_sigma) per frame, as an aerloc.heading_t the same way."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        log = lcm.EventLog(str(tmp), "w", overwrite=True)
        try:
            for step, (frame, utime, mpp) in enumerate(zip(frames, utimes, metres_per_pixel)):
                if attitudes is not None:
                    log.write_event(int(utime), attitude_channel, attitude_message(int(utime), *attitudes[step]).encode())
                if headings is not None:
                    log.write_event(int(utime), heading_channel, heading_message(int(utime), *headings[step]).encode())
                log.write_event(int(utime), channel, image_message(frame, int(utime), float(mpp)).encode())
        finally:
            log.close()


def attitude_message(utime: int, roll: float, pitch: float, altitude_agl: float):
    from ..runtime.messages import aerloc  # generated at build time, as in image_message

    message = aerloc.attitude_t()
    message.utime = utime
    message.roll, message.pitch, message.altitude_agl = float(roll), float(pitch), float(altitude_agl)
    return message


def heading_message(utime: int, yaw: float, yaw_sigma: float):
    from ..runtime.messages import aerloc  # generated at build time, as in image_message

    message = aerloc.heading_t()
    message.utime = utime
    message.yaw, message.yaw_sigma = float(yaw), float(yaw_sigma)
    return message


def image_message(frame: np.ndarray, utime: int, metres_per_pixel: float):
    # Imported here: the generated LCM code exists only after a build (train.runtime.messages).
    from ..runtime.messages import aerloc

    message = aerloc.image_t()
    message.utime = utime
    message.height, message.width = frame.shape[:2]
    message.encoding = aerloc.image_t.ENCODING_RGB8
    message.metres_per_pixel = metres_per_pixel
    message.data = frame.tobytes()
    message.size = len(message.data)
    return message


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--area", required=True, type=Path)
    parser.add_argument("--steps", type=int, default=200, help="steps (with --distance: at most this many)")
    parser.add_argument("--distance", type=float, default=None, help="fly until this many metres are flown")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rate", type=float, default=10.0, help="messages per second (simulated time is 1 s per step)")
    parser.add_argument("--footprint", type=float, default=115.2, help="camera footprint at scale 1, metres")
    parser.add_argument("--image-px", type=int, default=128)
    parser.add_argument("--truth", required=True, type=Path, help="CSV of the true poses")
    parser.add_argument("--lcm-url", default="", help="LCM provider URL (default: LCM's default udpm)")
    parser.add_argument("--channel", default="AERLOC_IMAGE")
    parser.add_argument("--log-out", type=Path, default=None,
                        help="offline: write the images to this LCM log instead of publishing them")
    parser.add_argument("--variant", default=None, help="appearance variant of the aerial imagery (train.appearance)")
    args = parser.parse_args(argv)
    try:
        if args.steps < 1 or args.rate <= 0 or args.footprint <= 0 or args.image_px < 16:
            raise ValueError("--steps ≥ 1, --rate > 0, --footprint > 0 and --image-px ≥ 16 required")
        if args.distance is not None and args.distance <= 0:
            raise ValueError("--distance must be > 0")
        area = load_area(args.area)
        if args.variant:
            area = replace(area, aerial=apply_variant(area.aerial, args.variant, area.transform.gsd))
        steps = args.steps if args.distance is None else max(args.steps, 100_000)
        flight = simulate_flight(area, steps, np.random.default_rng(args.seed), distance_m=args.distance)
        frames = render_camera(area, flight, args.footprint, args.image_px)
        metres_per_pixel = args.footprint * flight.scale / args.image_px
        utimes = step_utimes(len(flight))
        write_truth(args.truth, utimes, flight, metres_per_pixel)
        if args.log_out is not None:
            write_image_log(args.log_out, frames, utimes, metres_per_pixel, args.channel)
            return 0
    except (OSError, ValueError) as error:
        print(f"train.simulate: {error}", file=sys.stderr)
        return 1

    connection = lcm.LCM(args.lcm_url) if args.lcm_url else lcm.LCM()
    period = 1.0 / args.rate
    next_time = time.monotonic()
    for frame, utime, mpp in zip(frames, utimes, metres_per_pixel):
        connection.publish(args.channel, image_message(frame, utime, float(mpp)).encode())
        next_time += period
        time.sleep(max(0.0, next_time - time.monotonic()))
    return 0
