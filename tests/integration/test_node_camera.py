"""aerloc_node with a real camera (issue 19, docs/camera.md): frames of a distorting, tilting
pinhole camera and the autopilot's attitude_t in one LCM log, through the node's --camera path.

The frames are rendered here by ray casting (raw pixel → undistorted ray → body → level frame →
flat ground → aerial mosaic), independently of the rectifier's OpenCV maps and of the renderer of
the training crops, so that the test checks the geometry rather than agreeing with itself."""
import math

import numpy as np
import pytest
from scipy.ndimage import map_coordinates

from tests.integration.test_node_offline import GRID, MODEL, T0, read_log, run_offline, write_log
from train.runtime.messages import aerloc
from train.sim.area import load_area
from train.sim.simulate import FlightParameters, image_message, simulate_flight

WIDTH, HEIGHT = 480, 360
F = 240 / math.tan(math.radians(35))  # 70° horizontal field of view
K1, K2 = -0.12, 0.02
ALTITUDE_M = 220.0  # × the flight's altitude factor 0.8–1.25: 0.5–0.8 m/px at nadir
STEPS = 150
MAX_WALK_DEG = 10.0
TOO_TILTED = range(100, 104)  # 30° of roll: beyond the node's default 25°
NO_ATTITUDE = range(60, 63)   # the autopilot is silent: the last attitude is a second old


def write_calibration(path):
    path.write_text(f"""%YAML:1.0
---
image_width: {WIDTH}
image_height: {HEIGHT}
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ {F}, 0., {(WIDTH - 1) / 2}, 0., {F}, {(HEIGHT - 1) / 2}, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 5
   cols: 1
   dt: d
   data: [ {K1}, {K2}, 0., 0., 0. ]
""")
    return path


def undistorted_rays():
    """Unit-depth camera rays (x right, y down, z optical axis) of every raw pixel: OpenCV's
    radial model inverted by fixed-point iteration (it converges for this mild barrel)."""
    u, v = np.meshgrid(np.arange(WIDTH, dtype=np.float64), np.arange(HEIGHT, dtype=np.float64))
    xd, yd = (u - (WIDTH - 1) / 2) / F, (v - (HEIGHT - 1) / 2) / F
    x, y = xd.copy(), yd.copy()
    for _ in range(30):
        r2 = x * x + y * y
        radial = 1 + K1 * r2 + K2 * r2 * r2
        x, y = xd / radial, yd / radial
    return np.stack([x, y, np.ones_like(x)], axis=-1)


def level_from_body(roll, pitch):
    """Ry(pitch)·Rx(roll): body forward-right-down to the level frame of the same heading
    (docs/conventions.md, "Camera mounting and attitude")."""
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    return ry @ rx


BODY_FROM_CAMERA = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]], dtype=np.float64)  # image top = nose


def render_frame(area, rays, x, y, yaw, height, roll, pitch):
    """The raw RGB frame of the camera at (x, y, yaw) in the map frame, `height` metres above
    flat ground, at this roll and pitch."""
    d = rays @ (level_from_body(roll, pitch) @ BODY_FROM_CAMERA).T  # forward, right, down
    t = height / d[..., 2]
    forward, right = t * d[..., 0], t * d[..., 1]
    # Map frame ENU, yaw counter-clockwise from east; the right wing points to yaw − 90°.
    gx = x + forward * math.cos(yaw) + right * math.sin(yaw)
    gy = y + forward * math.sin(yaw) - right * math.cos(yaw)
    tr = area.transform
    col, row = (gx - tr.x0) / tr.gsd - 0.5, (tr.y0 - gy) / tr.gsd - 0.5
    frame = np.stack([map_coordinates(area.aerial[..., c].astype(np.float32), [row, col], order=1)
                      for c in range(3)], axis=-1)
    return np.clip(np.round(frame), 0, 255).astype(np.uint8)


def attitude_message(utime, roll, pitch, altitude):
    m = aerloc.attitude_t()
    m.utime, m.roll, m.pitch, m.altitude_agl = utime, roll, pitch, altitude
    return m


@pytest.fixture(scope="module")
def flight_logs(tmp_path_factory):
    """Three logs of the same frames: one with the true attitude, one whose attitude_t says level
    (the height is the same in both, so that only the attitude differs), and one without any
    attitude_t, whose image_t states the nadir scale instead (a camera without an autopilot link)."""
    directory = tmp_path_factory.mktemp("camera")
    area = load_area(GRID.parent)
    rng = np.random.default_rng(19)
    flight = simulate_flight(area, STEPS, rng, FlightParameters(margin_m=250.0))
    walk = np.clip(np.cumsum(rng.normal(0, 2.0, (STEPS, 2)), axis=0), -MAX_WALK_DEG, MAX_WALK_DEG)
    roll, pitch = np.radians(walk[:, 0]), np.radians(walk[:, 1])
    roll[list(TOO_TILTED)] = math.radians(30.0)
    rays = undistorted_rays()
    true_events, level_events, none_events = [], [], []
    for k in range(STEPS):
        utime = T0 + 1_000_000 * k
        height = ALTITUDE_M * flight.scale[k]
        frame = render_frame(area, rays, flight.x[k], flight.y[k], flight.yaw[k], height, roll[k], pitch[k])
        # metres_per_pixel 0: the scale comes from the height (altitude / f).
        image = (utime, "AERLOC_IMAGE", image_message(frame, utime, 0.0).encode())
        if k not in NO_ATTITUDE:
            # The autopilot's attitude 5 ms before the frame (within the default 50 ms).
            true_events.append((utime - 5000, "AERLOC_ATTITUDE",
                                attitude_message(utime - 5000, roll[k], pitch[k], height).encode()))
            level_events.append((utime - 5000, "AERLOC_ATTITUDE",
                                 attitude_message(utime - 5000, 0.0, 0.0, height).encode()))
        true_events.append(image)
        level_events.append(image)
        none_events.append((utime, "AERLOC_IMAGE", image_message(frame, utime, height / F).encode()))
    write_log(directory / "true.lcmlog", true_events)
    write_log(directory / "level.lcmlog", level_events)
    write_log(directory / "none.lcmlog", none_events)
    write_calibration(directory / "camera.yaml")
    return directory, flight


def pose_errors(run, flight):
    poses = run["AERLOC_POSE"]
    assert [p.utime for p in poses] == [T0 + 1_000_000 * k for k in range(STEPS)]
    return np.array([math.hypot(p.x - flight.x[k], p.y - flight.y[k]) for k, p in enumerate(poses)])


def test_attitude_rectified_frames_localise_better_than_level_ones(executable, flight_logs):
    directory, flight = flight_logs
    runs = {}
    for name in ("true", "level"):
        result = run_offline(executable, directory / f"{name}.lcmlog", directory / f"{name}.out.lcmlog",
                             "--camera", str(directory / "camera.yaml"), timeout=300)
        assert result.returncode == 0, result.stderr
        runs[name] = read_log(directory / f"{name}.out.lcmlog")
        status = runs[name]["AERLOC_STATUS"][-1]
        assert status.images_received == STEPS and status.images_dropped == 0
        assert status.attitude_missing == len(NO_ATTITUDE)
        assert status.images_unknown_scale == len(NO_ATTITUDE)  # no height without an attitude_t either
        unrectifiable = len(TOO_TILTED) if name == "true" else 0
        assert status.images_unrectifiable == unrectifiable, result.stderr
        assert status.images_processed == STEPS  # predicted-only frames are processed too
        assert f"too tilted {unrectifiable}," in result.stderr
        # Each of them rectified for the odometry only (the 480 × 360 frame still shows about
        # two thirds of the working footprint at 30° of roll).
        assert f"odometry only {unrectifiable}, predicted only 0" in result.stderr
        assert status.updates_skipped == unrectifiable
    # The too-tilted frames were not weighed (no update), but their partial nadir views gave
    # odometry, and the first level frame after them matched against the last one.
    true_run = runs["true"]
    for k in TOO_TILTED:
        assert true_run["AERLOC_STATUS"][k].average_likelihood == 0.0
    for k in range(TOO_TILTED[0], TOO_TILTED[-1] + 2):
        assert true_run["AERLOC_ODOMETRY"][k].valid, k
    assert [s.images_unrectifiable for s in true_run["AERLOC_STATUS"]][TOO_TILTED[0] - 1:TOO_TILTED[-1] + 1] == \
        list(range(len(TOO_TILTED) + 1))
    # Without the attitude, a tilt change between frames reads as metres of motion (at 200 m,
    # 1° moves the nadir point 3.5 m): the odometry is where rectification shows most.
    odometry = {name: odometry_errors(run, flight) for name, run in runs.items()}
    assert np.median(odometry["true"]) < 0.5
    assert np.median(odometry["true"]) * 5 < np.median(odometry["level"])
    # And the poses, once locked (from a uniform start): the last third of the flight.
    poses = {name: pose_errors(run, flight)[STEPS * 2 // 3:] for name, run in runs.items()}
    print({name: float(np.median(e)) for name, e in poses.items()},
          {name: float(np.median(e)) for name, e in odometry.items()})
    assert np.median(poses["true"]) < 40.0
    assert np.median(poses["true"]) < np.median(poses["level"])


def test_without_attitude_t_the_attitude_from_the_frames_measures_the_motion(executable, flight_logs):
    # No attitude_t at all: by default the node estimates roll and pitch from the raw frames
    # (--visual-attitude); off, it rectifies them as if level, and every tilt change between two
    # frames reads as motion.
    directory, flight = flight_logs
    odometry = {}
    for visual in ("on", "off"):
        out = directory / f"none_{visual}.out.lcmlog"
        result = run_offline(executable, directory / "none.lcmlog", out, "--camera", str(directory / "camera.yaml"),
                             "--visual-attitude", visual, timeout=300)
        assert result.returncode == 0, result.stderr
        run = read_log(out)
        status = run["AERLOC_STATUS"][-1]
        assert status.images_processed == STEPS and status.attitude_missing == STEPS
        assert status.images_unknown_scale == 0  # image_t states the scale
        estimated = STEPS if visual == "on" else 0
        assert f"attitude from the frames {estimated} (held" in result.stderr, result.stderr
        odometry[visual] = odometry_errors(run, flight)
    print({name: float(np.median(e)) for name, e in odometry.items()})
    assert np.median(odometry["on"]) < 1.5
    assert np.median(odometry["on"]) * 3 < np.median(odometry["off"])


def odometry_errors(run, flight):
    """|measured − true| motion (forward, left) of every valid odometry_t, metres."""
    errors = []
    for k in range(1, STEPS):
        o = run["AERLOC_ODOMETRY"][k]
        if o.valid:
            dx, dy = flight.x[k] - flight.x[k - 1], flight.y[k] - flight.y[k - 1]
            c, s = math.cos(flight.yaw[k - 1]), math.sin(flight.yaw[k - 1])
            errors.append(math.hypot(o.forward - (c * dx + s * dy), o.left - (-s * dx + c * dy)))
    assert len(errors) > STEPS * 0.9
    return np.array(errors)


def test_without_camera_the_node_does_not_subscribe_to_attitude(executable, flight_logs, tmp_path):
    # The same log without --camera: attitude_t is ignored (the raw frames go in as they come).
    directory, _ = flight_logs
    result = run_offline(executable, directory / "true.lcmlog", tmp_path / "out.lcmlog", "--max-images", "3",
                         "--particles", "2000", "--min-particles", "1000")
    assert result.returncode == 0, result.stderr
    status = read_log(tmp_path / "out.lcmlog")["AERLOC_STATUS"][-1]
    assert status.images_received == 3 and status.attitude_missing == 0 and status.images_unrectifiable == 0
    assert "AERLOC_ATTITUDE" not in result.stderr


@pytest.mark.parametrize("content, words", [
    (None, "no_such_camera.yaml"),
    ("image_width: 480\n", "camera_matrix"),
    ("not: [a calibration", "camera.yaml"),
])
def test_bad_calibration_is_a_one_line_error(executable, tmp_path, content, words):
    camera = tmp_path / ("no_such_camera.yaml" if content is None else "camera.yaml")
    if content is not None:
        camera.write_text("%YAML:1.0\n---\n" + content)
    write_log(tmp_path / "in.lcmlog", [(T0, "OTHER_CHANNEL", b"x")])
    result = run_offline(executable, tmp_path / "in.lcmlog", tmp_path / "out.lcmlog", "--camera", str(camera))
    assert result.returncode == 1
    assert words in result.stderr and len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert not (tmp_path / "out.lcmlog").exists()


@pytest.mark.parametrize("option", ["--max-tilt-deg", "--odometry-max-tilt-deg"])
def test_camera_options_without_camera_are_usage_errors(executable, tmp_path, option):
    write_log(tmp_path / "in.lcmlog", [(T0, "OTHER_CHANNEL", b"x")])
    result = run_offline(executable, tmp_path / "in.lcmlog", tmp_path / "out.lcmlog", option, "20")
    assert result.returncode == 2 and "--camera" in result.stderr
