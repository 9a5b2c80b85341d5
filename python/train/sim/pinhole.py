"""A real camera's frames for the evaluation (issue 19, item 6): a pinhole camera with OpenCV's lens
distortion, at an attitude (roll, pitch, yaw) and a height above flat ground, over an area's aerial
mosaic. Rendered by ray casting of its own, not by the function that renders the training crops
(train.core.geometry.render_views), so that the evaluation does not test the training data.

Conventions are the node's (docs/conventions.md, "Camera mounting and attitude"; docs/camera.md):
body axes forward–right–down, roll > 0 right wing down, pitch > 0 nose up (Z-Y-X Euler angles as
MAVLink ATTITUDE reports them), the camera along the body's down axis with the image top towards
the nose (aerloc::NadirRectifierParams::body_from_camera), OpenCV's pixel centres at integer
coordinates. :func:`rectify_to_nadir` is the node's aerloc::NadirRectifier formula in Python: what
the tests check the renderer against, and what the flights' embedding diagnostic shows the model.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..core.atomic import write_text
from ..core.geometry import GeoTransform

# Camera axes (OpenCV: x right, y down, z optical axis) in the body frame (forward, right, down):
# columns are the camera's x, y, z. The node's default mounting (nadir_rectifier.hpp).
BODY_FROM_CAMERA = np.array([[0.0, -1.0, 0.0],
                             [1.0, 0.0, 0.0],
                             [0.0, 0.0, 1.0]])

MIN_SIDE_PX, MAX_SIDE_PX = 16, 8192
DISTORTION_NAMES = ("k1", "k2", "p1", "p2", "k3")


@dataclass(frozen=True)
class PinholeCamera:
    """Intrinsics and distortion (k1, k2, p1, p2, k3 of cv::projectPoints) of frames of
    width × height pixels, pixel centres at integer coordinates (OpenCV's)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)

    def __post_init__(self):
        for name in ("width", "height"):
            value = getattr(self, name)
            if not (isinstance(value, (int, np.integer)) and MIN_SIDE_PX <= value <= MAX_SIDE_PX):
                raise ValueError(f"pinhole camera: {name} must be an integer in [{MIN_SIDE_PX}, {MAX_SIDE_PX}], not {value!r}")
        values = (self.fx, self.fy, self.cx, self.cy, *self.distortion)
        if len(self.distortion) != 5 or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
            raise ValueError("pinhole camera: fx, fy, cx, cy and five distortion coefficients must be finite numbers")
        if self.fx <= 0 or self.fy <= 0:
            raise ValueError(f"pinhole camera: fx and fy must be > 0, not {self.fx}, {self.fy}")
        if not (-0.5 <= self.cx <= self.width - 0.5 and -0.5 <= self.cy <= self.height - 0.5):
            raise ValueError(f"pinhole camera: principal point ({self.cx}, {self.cy}) outside the frame")
        # The node refuses larger coefficients (camera_model.hpp); the camera must be one it can load.
        if max(abs(k) for k in self.distortion) > 1000:
            raise ValueError("pinhole camera: distortion coefficients must be within ±1000")
        # Inside the frame the distortion must be invertible: else a pixel sees two ground points
        # and cv::undistortPoints (the node's and the renderer's inverse) is not an inverse.
        corners = _frame_border(self.width, self.height)
        rays = cv2.undistortPointsIter(corners, self.camera_matrix, self.dist_coeffs, None, None, _ITERATION)
        back, _ = cv2.projectPoints(np.concatenate([rays, np.ones((len(rays), 1, 1))], axis=2),
                                    np.zeros(3), np.zeros(3), self.camera_matrix, self.dist_coeffs)
        if not np.all(np.abs(back - corners) < 0.01):
            raise ValueError(f"pinhole camera: the distortion {self.distortion} folds back inside the frame")

    @classmethod
    def from_fov(cls, width: int, height: int, fov_deg: float,
                 distortion=(0.0, 0.0, 0.0, 0.0, 0.0)) -> "PinholeCamera":
        """Square pixels, ``fov_deg`` across the width (distortion-free), principal point at the
        frame's centre."""
        if not (isinstance(fov_deg, (int, float)) and 1 <= fov_deg <= 150):
            raise ValueError(f"pinhole camera: fov_deg must be in [1, 150], not {fov_deg!r}")
        focal = (width / 2) / math.tan(math.radians(fov_deg) / 2)
        return cls(width, height, focal, focal, width / 2 - 0.5, height / 2 - 0.5, tuple(float(k) for k in distortion))

    @property
    def camera_matrix(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def dist_coeffs(self) -> np.ndarray:
        return np.array(self.distortion, dtype=np.float64)

    @property
    def focal_px(self) -> float:
        """√(fx·fy): the node's f, so that a nadir frame's metres per pixel is altitude / f."""
        return math.sqrt(self.fx * self.fy)


_ITERATION = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)


def _frame_border(width: int, height: int, per_side: int = 16) -> np.ndarray:
    """Points along the frame's outer edge (−0.5 … size − 0.5), N×1×2 float64."""
    t = np.arange(per_side) / per_side
    x0, y0, x1, y1 = -0.5, -0.5, width - 0.5, height - 0.5
    points = np.concatenate([np.stack([x0 + t * (x1 - x0), np.full_like(t, y0)], 1),
                             np.stack([np.full_like(t, x1), y0 + t * (y1 - y0)], 1),
                             np.stack([x1 - t * (x1 - x0), np.full_like(t, y1)], 1),
                             np.stack([np.full_like(t, x0), y1 - t * (y1 - y0)], 1)])
    return points.reshape(-1, 1, 2)


@functools.lru_cache(maxsize=4)
def camera_rays(camera: PinholeCamera) -> np.ndarray:
    """The ray each pixel records, (H·W)×3 in the camera's axes with z = 1: the lens's distortion
    undone per pixel, so that the rendered frame is the distorted one the lens delivers. Cached:
    it does not change along a flight."""
    u, v = np.meshgrid(np.arange(camera.width, dtype=np.float64), np.arange(camera.height, dtype=np.float64))
    pixels = np.stack([u.ravel(), v.ravel()], axis=1).reshape(-1, 1, 2)
    if any(camera.distortion):
        normalised = cv2.undistortPointsIter(pixels, camera.camera_matrix, camera.dist_coeffs, None, None,
                                             _ITERATION).reshape(-1, 2)
    else:
        normalised = (pixels.reshape(-1, 2) - (camera.cx, camera.cy)) / (camera.fx, camera.fy)
    # float32: the per-frame arithmetic on a million rays is the renderer's cost; 1e-7 of a
    # normalised coordinate is far below a pixel.
    return np.concatenate([normalised, np.ones((len(normalised), 1))], axis=1).astype(np.float32)


def _rx(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _ry(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rz(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def ned_from_camera(yaw: float, roll: float, pitch: float) -> np.ndarray:
    """Camera axes in north–east–down. ``yaw`` is the map's (REP-103: counter-clockwise from east,
    docs/conventions.md); the aerospace heading is clockwise from north, π/2 − yaw."""
    return _rz(math.pi / 2 - yaw) @ _ry(pitch) @ _rx(roll) @ BODY_FROM_CAMERA


def render_pinhole(mosaic: np.ndarray, transform: GeoTransform, camera: PinholeCamera, x: float, y: float,
                   yaw: float, altitude_m: float, roll: float = 0.0, pitch: float = 0.0,
                   motion_blur_px: int = 0) -> np.ndarray:
    """The frame (H×W×C uint8, the mosaic's channels) the camera at map position (x, y), ``altitude_m``
    above flat ground, records: every pixel's ray meets the ground plane and samples the mosaic there
    (bilinear, cv2.remap; rays that miss the ground or leave the mosaic see black, as the training
    renderer's padding). ``motion_blur_px``: a box of that many pixels along the image's vertical
    (the flight direction of a forward-looking mounting's nadir view), 0 or 1 for none."""
    if not (altitude_m > 0 and math.isfinite(altitude_m)):
        raise ValueError(f"pinhole render: altitude must be a positive number of metres, not {altitude_m}")
    if not all(math.isfinite(v) for v in (x, y, yaw, roll, pitch)):
        raise ValueError("pinhole render: position and attitude must be finite")
    if abs(roll) >= math.pi / 2 or abs(pitch) >= math.pi / 2:
        raise ValueError(f"pinhole render: roll and pitch must be within ±90°, not {math.degrees(roll):.1f}°, "
                         f"{math.degrees(pitch):.1f}°")
    if not (isinstance(motion_blur_px, (int, np.integer)) and motion_blur_px >= 0):
        raise ValueError(f"pinhole render: motion_blur_px must be an integer ≥ 0, not {motion_blur_px!r}")
    rays = camera_rays(camera) @ ned_from_camera(yaw, roll, pitch).T.astype(np.float32)
    down = rays[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        reach = np.where(down > 1e-6, np.float32(altitude_m) / down, np.nan).astype(np.float32)
    # Mosaic pixel coordinates in OpenCV's convention (centres at integers: GDAL corner − 0.5); the
    # position in float64 (map coordinates are large), the offsets from it in float32 (speed).
    col, row = transform.world_to_pixel(x, y)
    scale = np.float32(1.0 / transform.gsd)
    map_x = np.nan_to_num(np.float32(col - 0.5) + reach * rays[:, 1] * scale, nan=-10.0)
    map_y = np.nan_to_num(np.float32(row - 0.5) - reach * rays[:, 0] * scale, nan=-10.0)
    map_x, map_y = map_x.reshape(camera.height, camera.width), map_y.reshape(camera.height, camera.width)
    frame = cv2.remap(mosaic, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    if frame.ndim == 2 and mosaic.ndim == 3:  # cv2 drops a single channel's axis
        frame = frame[..., None]
    if motion_blur_px > 1:
        kernel = np.full((motion_blur_px, 1), 1.0 / motion_blur_px, dtype=np.float32)
        frame = cv2.filter2D(frame, -1, kernel, borderType=cv2.BORDER_REPLICATE)
    return frame


def rectify_to_nadir(frame: np.ndarray, camera: PinholeCamera, roll: float, pitch: float, raw_metres_per_pixel: float,
                     working_px: int, working_metres_per_pixel: float) -> np.ndarray:
    """The node's rectification of a raw frame (aerloc::NadirRectifier::rectify, nadir_rectifier.cpp):
    a working pixel p shows the raw pixel distort(K, D; R⁻¹·K_w⁻¹·p), R = Cᵀ·Ry(θ)·Rx(φ)·C,
    K_w = [[f_w, 0, W/2 − ½], [0, f_w, H/2 − ½], [0, 0, 1]], f_w = f·m_raw/m_w; a raw frame 2× or
    more finer than the working one is first averaged over n × n blocks (INTER_AREA). Without the
    node's cache steps and tilt/footprint checks. BORDER_REPLICATE as the node."""
    f = camera.focal_px
    f_working = f * raw_metres_per_pixel / working_metres_per_pixel
    K = camera.camera_matrix
    block = max(1, int(math.floor(f / f_working)))
    if block > 1:
        # Block pixel j averages raw pixels n·j … n·j + n − 1, whose centre is n·j + (n − 1)/2.
        height, width = frame.shape[0] // block * block, frame.shape[1] // block * block
        frame = cv2.resize(frame[:height, :width], (width // block, height // block), interpolation=cv2.INTER_AREA)
        K = np.array([[camera.fx / block, 0.0, (camera.cx - (block - 1) / 2) / block],
                      [0.0, camera.fy / block, (camera.cy - (block - 1) / 2) / block], [0.0, 0.0, 1.0]])
    rotation = BODY_FROM_CAMERA.T @ _ry(pitch) @ _rx(roll) @ BODY_FROM_CAMERA
    centre = working_px / 2 - 0.5
    K_working = np.array([[f_working, 0.0, centre], [0.0, f_working, centre], [0.0, 0.0, 1.0]])
    map_x, map_y = cv2.initUndistortRectifyMap(K, camera.dist_coeffs, rotation, K_working,
                                               (working_px, working_px), cv2.CV_32FC1)
    return cv2.remap(frame, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def write_calibration(path: Path, camera: PinholeCamera) -> None:
    """The camera as the OpenCV calibration YAML the node's --camera reads (docs/camera.md):
    image_width, image_height, camera_matrix, distortion_coefficients (5×1)."""
    # In memory, then one atomic write; the ".yaml" name only picks the format.
    storage = cv2.FileStorage(".yaml", cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_MEMORY)
    storage.write("image_width", camera.width)
    storage.write("image_height", camera.height)
    storage.write("camera_matrix", camera.camera_matrix)
    storage.write("distortion_coefficients", camera.dist_coeffs.reshape(5, 1))
    write_text(path, storage.releaseAndGetString())


def attitude_walk(steps: int, limit_deg: float, step_deg: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Roll and pitch (radians) as independent random walks from level: N(0, step_deg) per step,
    reflected at ±limit_deg (turns and gusts; the optical axis's tilt reaches up to √2 × the limit
    when both are near it)."""
    if not (steps >= 1 and 0 <= limit_deg < 90 and step_deg >= 0):
        raise ValueError(f"attitude walk: steps ≥ 1, limit in [0, 90)° and step ≥ 0 required, not "
                         f"{steps}, {limit_deg}, {step_deg}")
    angles = np.zeros((2, steps))
    for step in range(1, steps):
        angles[:, step] = angles[:, step - 1] + rng.normal(0.0, step_deg, 2)
        # Reflect off the bounds (a step never exceeds twice the range in practice: clip guards it).
        angles[:, step] = np.where(angles[:, step] > limit_deg, 2 * limit_deg - angles[:, step], angles[:, step])
        angles[:, step] = np.where(angles[:, step] < -limit_deg, -2 * limit_deg - angles[:, step], angles[:, step])
        angles[:, step] = np.clip(angles[:, step], -limit_deg, limit_deg)
    roll, pitch = np.radians(angles)
    return roll, pitch
