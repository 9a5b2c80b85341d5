"""aerloc_node's offline mode: an LCM log of camera frames in, an LCM log of its output out."""
import dataclasses
import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import lcm
import numpy as np
import pytest
from rasterio.warp import transform

from train.core.geometry import GeoTransform
from train.grid.format import read_grid
from train.runtime.messages import aerloc
from train.sim.area import load_area
from train.sim.simulate import FlightParameters, image_message, render_camera, simulate_flight
from train.terrain.terrain_map import read_terrain_map, write_terrain_map

REPO_ROOT = Path(__file__).resolve().parents[2]
GRID = REPO_ROOT / "demo" / "grid.bin"
MODEL = REPO_ROOT / "models" / "image.onnx"
FOOTPRINT_M, IMAGE_PX = 115.2, 128
T0 = 1_700_000_000_000_000  # µs
# Fewer particles than the default: this checks the plumbing, not the filter.
SMALL_FILTER = ["--particles", "2000", "--min-particles", "1000"]


def image_messages(steps, seed=0):
    area = load_area(REPO_ROOT / "demo")
    flight = simulate_flight(area, steps, np.random.default_rng(seed))
    frames = render_camera(area, flight, FOOTPRINT_M, IMAGE_PX)
    metres_per_pixel = FOOTPRINT_M * flight.scale / IMAGE_PX
    return [image_message(frame, T0 + 1_000_000 * step, float(mpp))
            for step, (frame, mpp) in enumerate(zip(frames, metres_per_pixel))]


def write_log(path, events):
    log = lcm.EventLog(str(path), "w", overwrite=True)
    for timestamp, channel, data in events:
        log.write_event(timestamp, channel, data)
    log.close()


def read_log(path):
    """{channel: [decoded messages]} in log order."""
    types = {"AERLOC_POSE": aerloc.pose_t, "AERLOC_ODOMETRY": aerloc.odometry_t, "AERLOC_STATUS": aerloc.status_t}
    out = {channel: [] for channel in types}
    for event in lcm.EventLog(str(path), "r"):
        out[event.channel].append(types[event.channel].decode(event.data))
    return out


def run_offline(executable, log_in, log_out, *arguments, prefix=(), timeout=120):
    return subprocess.run([*prefix, str(executable("aerloc_node")), "--grid", str(GRID), "--model", str(MODEL),
                           "--log-in", str(log_in), "--log-out", str(log_out), *arguments],
                          capture_output=True, text=True, timeout=timeout)


def pose_fields(pose):
    return {name: getattr(pose, name) for name in pose.__slots__}


def test_one_pose_per_image_and_reproducible(executable, tmp_path):
    images = image_messages(6)
    events = [(image.utime, "AERLOC_IMAGE", image.encode()) for image in images]
    events.insert(3, (images[2].utime + 1, "OTHER_CHANNEL", b"not an image"))  # ignored, as live
    write_log(tmp_path / "in.lcmlog", events)
    runs = []
    for name in ("a.lcmlog", "b.lcmlog"):
        result = run_offline(executable, tmp_path / "in.lcmlog", tmp_path / name, *SMALL_FILTER)
        assert result.returncode == 0, result.stderr
        assert "images processed 6, dropped 0" in result.stderr
        runs.append(read_log(tmp_path / name))
    utimes = [image.utime for image in images]
    for run in runs:
        assert [pose.utime for pose in run["AERLOC_POSE"]] == utimes
        assert [odometry.utime for odometry in run["AERLOC_ODOMETRY"]] == utimes
        assert [status.images_processed for status in run["AERLOC_STATUS"]] == list(range(1, 7))
        assert not run["AERLOC_ODOMETRY"][0].valid  # no previous frame
        assert sum(odometry.valid for odometry in run["AERLOC_ODOMETRY"]) >= 4
    assert [pose_fields(p) for p in runs[0]["AERLOC_POSE"]] == [pose_fields(p) for p in runs[1]["AERLOC_POSE"]]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.lcmlog", "b.lcmlog", "in.lcmlog"]  # no leftovers


def test_needs_no_network(executable, tmp_path):
    # A fresh namespace without a multicast route: live mode would refuse to start there.
    write_log(tmp_path / "in.lcmlog", [(image.utime, "AERLOC_IMAGE", image.encode()) for image in image_messages(2)])
    result = run_offline(executable, tmp_path / "in.lcmlog", tmp_path / "out.lcmlog", *SMALL_FILTER,
                         prefix=["unshare", "-rn"])
    assert result.returncode == 0, result.stderr
    assert len(read_log(tmp_path / "out.lcmlog")["AERLOC_POSE"]) == 2


def bad_input(directory, kind):
    """An input log path that is wrong in the given way (a good one for "good")."""
    path = directory / f"{kind}.lcmlog"
    if kind == "good":
        write_log(path, [(T0, "AERLOC_IMAGE", image_messages(1)[0].encode())])
    elif kind == "directory":
        path.mkdir()
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind == "text":
        path.write_text("hello, not a log")
    return path


@pytest.mark.parametrize("kind, output, words", [
    ("missing", "out.lcmlog", "missing.lcmlog"),
    ("directory", "out.lcmlog", "Is a directory"),
    ("empty", "out.lcmlog", "empty"),
    ("text", "out.lcmlog", "not an LCM log"),
    ("good", "no/such/dir/out.lcmlog", "no/such/dir/out.lcmlog"),
])
def test_bad_logs_are_one_line_errors(executable, tmp_path, kind, output, words):
    result = run_offline(executable, bad_input(tmp_path, kind), tmp_path / output)
    assert result.returncode == 1
    assert words in result.stderr and len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert not (tmp_path / "out.lcmlog").exists()


@pytest.mark.parametrize("arguments, words", [
    (["--log-in", "in.lcmlog"], "--log-out"),
    (["--log-out", "out.lcmlog"], "--log-in"),
    (["--log-in", "a.lcmlog", "--log-out", "b.lcmlog", "--lcm-url", "udpm://"], "--lcm-url"),
    (["--log-in", "a?speed=1", "--log-out", "b.lcmlog"], "'?'"),
])
def test_offline_usage_errors(executable, arguments, words):
    result = subprocess.run([str(executable("aerloc_node")), "--grid", str(GRID), *arguments],
                            capture_output=True, text=True, timeout=30)
    assert result.returncode == 2 and words in result.stderr


# A user without liblcm-bin may skip this; CI (CI=true) installs it, so there a missing tool fails.
@pytest.mark.skipif(not os.environ.get("CI") and (shutil.which("lcm-logger") is None
                                                  or shutil.which("lcm-logplayer") is None),
                    reason="LCM command-line tools (liblcm-bin) not installed")
def test_standard_lcm_tools_interoperate(executable, lcm_network, tmp_path):
    """lcm-logger's log is a valid input; lcm-logplayer replays the node's output log."""
    images = image_messages(3)
    logger = subprocess.Popen(["lcm-logger", f"--lcm-url={lcm_network}", "--channel=AERLOC_IMAGE", "-q",
                               str(tmp_path / "recorded.lcmlog")], stderr=subprocess.PIPE, text=True)
    try:
        connection = lcm.LCM(lcm_network)
        time.sleep(1.0)  # lcm-logger prints nothing when ready with -q: give it time to subscribe
        for image in images:
            connection.publish("AERLOC_IMAGE", image.encode())
            time.sleep(0.05)
        time.sleep(0.5)
    finally:
        logger.send_signal(signal.SIGINT)
        logger.wait(10)
    result = run_offline(executable, tmp_path / "recorded.lcmlog", tmp_path / "out.lcmlog", *SMALL_FILTER)
    assert result.returncode == 0, result.stderr
    assert [pose.utime for pose in read_log(tmp_path / "out.lcmlog")["AERLOC_POSE"]] == [i.utime for i in images]

    poses = []
    connection.subscribe("AERLOC_POSE", lambda _, data: poses.append(aerloc.pose_t.decode(data)))
    player = subprocess.Popen(["lcm-logplayer", f"--lcm-url={lcm_network}", "--speed=10",
                               str(tmp_path / "out.lcmlog")], stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 20
        while len(poses) < len(images) and time.monotonic() < deadline:
            connection.handle_timeout(100)
    finally:
        player.wait(20)
    assert [pose.utime for pose in poses] == [image.utime for image in images]


@pytest.mark.parametrize("measurement, odometry", [("brief", "flow"), ("terrain-counts", "homography"),
                                                   ("object-counts", "flow")])
def test_second_paper_measurements_and_odometry_run_on_the_demo_terrain_map(executable, tmp_path, measurement,
                                                                             odometry):
    images = image_messages(6)
    write_log(tmp_path / "in.lcmlog", [(image.utime, "AERLOC_IMAGE", image.encode()) for image in images])
    result = run_offline(executable, tmp_path / "in.lcmlog", tmp_path / "out.lcmlog", *SMALL_FILTER,
                         "--measurement", measurement, "--odometry", odometry,
                         "--terrain-map", str(REPO_ROOT / "demo" / "terrain.tmap"),
                         "--terrain-model", str(REPO_ROOT / "models" / "terrain.onnx"),
                         "--detector-model", str(REPO_ROOT / "models" / "detector.onnx"))
    assert result.returncode == 0, result.stderr
    assert "terrain map" in result.stderr and "images processed 6, dropped 0" in result.stderr
    run = read_log(tmp_path / "out.lcmlog")
    assert [pose.utime for pose in run["AERLOC_POSE"]] == [image.utime for image in images]
    assert sum(odometry.valid for odometry in run["AERLOC_ODOMETRY"]) >= 4
    assert all(np.isfinite([pose.x, pose.y, pose.yaw]).all() for pose in run["AERLOC_POSE"])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_brief_on_terrain_classes_tracks_the_aircraft_from_a_prior(executable, tmp_path, seed):
    # Paper 2's BRIEF measurement with its Lucas-Kanade odometry, started from a 150 m prior: the
    # terrain classes pull the estimate onto the truth (measured: final error 5-10 m, median
    # 2-5 m over these seeds); odometry alone from the prior's centre stays where the prior put it.
    steps = 40
    flight = simulate_flight(load_area(REPO_ROOT / "demo"), steps, np.random.default_rng(0))  # image_messages'
    images = image_messages(steps)
    write_log(tmp_path / "in.lcmlog", [(image.utime, "AERLOC_IMAGE", image.encode()) for image in images])
    prior = "%.8f,%.8f,150,%.3f,10" % (*latlon(flight.x[0], flight.y[0]), np.degrees(flight.yaw[0]))
    result = run_offline(executable, tmp_path / "in.lcmlog", tmp_path / "out.lcmlog", *SMALL_FILTER,
                         "--measurement", "brief", "--odometry", "flow", "--prior", prior, "--seed", str(seed),
                         "--terrain-map", str(REPO_ROOT / "demo" / "terrain.tmap"),
                         "--terrain-model", str(REPO_ROOT / "models" / "terrain.onnx"))
    assert result.returncode == 0, result.stderr
    poses = read_log(tmp_path / "out.lcmlog")["AERLOC_POSE"]
    errors = np.hypot(np.array([p.x for p in poses]) - flight.x, np.array([p.y for p in poses]) - flight.y)
    assert errors[-1] < 30.0 and np.median(errors) < 20.0, errors.round(1)


def test_terrain_map_of_another_area_is_refused(executable, tmp_path):
    terrain = read_terrain_map(REPO_ROOT / "demo" / "terrain.tmap")
    t = terrain.transform
    moved = dataclasses.replace(terrain, transform=GeoTransform(t.x0 + 50_000, t.y0, t.gsd))
    write_terrain_map(moved, tmp_path / "elsewhere.tmap")
    write_log(tmp_path / "in.lcmlog", [(m.utime, "AERLOC_IMAGE", m.encode()) for m in image_messages(2)])
    result = run_offline(executable, tmp_path / "in.lcmlog", tmp_path / "out.lcmlog", "--measurement", "brief",
                         "--terrain-map", str(tmp_path / "elsewhere.tmap"),
                         "--terrain-model", str(REPO_ROOT / "models" / "terrain.onnx"))
    assert result.returncode == 1
    assert "does not overlap" in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out.lcmlog").exists()


def test_terrain_map_from_another_colour_decoding_is_refused(executable, tmp_path):
    terrain = read_terrain_map(REPO_ROOT / "demo" / "terrain.tmap")
    write_terrain_map(dataclasses.replace(terrain, decoding_sha256="0" * 64), tmp_path / "other.tmap")
    write_log(tmp_path / "in.lcmlog", [(m.utime, "AERLOC_IMAGE", m.encode()) for m in image_messages(2)])
    for measurement in ("brief", "object-counts"):
        result = run_offline(executable, tmp_path / "in.lcmlog", tmp_path / "out.lcmlog", "--measurement", measurement,
                             "--terrain-map", str(tmp_path / "other.tmap"),
                             "--terrain-model", str(REPO_ROOT / "models" / "terrain.onnx"),
                             "--detector-model", str(REPO_ROOT / "models" / "detector.onnx"))
        assert result.returncode == 1, measurement
        assert "another map colour decoding" in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_particle_cloud_follows_each_pose(executable, tmp_path):
    steps, most = 6, 300
    write_log(tmp_path / "in.lcmlog", [(image.utime, "AERLOC_IMAGE", image.encode()) for image in image_messages(steps)])
    result = run_offline(executable, tmp_path / "in.lcmlog", tmp_path / "out.lcmlog", *SMALL_FILTER,
                         "--particles-channel", "AERLOC_PARTICLES", "--particles-max", str(most))
    assert result.returncode == 0, result.stderr
    events = [(event.channel, event.data) for event in lcm.EventLog(str(tmp_path / "out.lcmlog"), "r")]
    # Each cloud comes right after its pose, with its utime.
    assert [channel for channel, _ in events] == \
        ["AERLOC_POSE", "AERLOC_PARTICLES", "AERLOC_ODOMETRY", "AERLOC_STATUS"] * steps
    grid = read_grid(GRID)
    x_min, y_max = grid.node_position(0, 0)
    x_max, y_min = grid.node_position(grid.width - 1, grid.height - 1)
    # The particles start inside the grid and only the odometry moves them (at most the flight's
    # top speed per step, with the motion noise on top).
    margin = steps * FlightParameters().speed_max * FlightParameters().step_s + 50.0
    for k in range(steps):
        pose = aerloc.pose_t.decode(events[4 * k][1])
        cloud = aerloc.particles_t.decode(events[4 * k + 1][1])
        assert cloud.utime == pose.utime
        if k + 1 < steps:  # the cloud after this step's resampling: the next estimate's particles
            assert cloud.total == aerloc.pose_t.decode(events[4 * (k + 1)][1]).particles
        assert 0 < cloud.count <= most
        x, y, yaw = (np.array(values) for values in (cloud.x, cloud.y, cloud.yaw))
        assert len(x) == len(y) == len(yaw) == cloud.count
        assert np.isfinite(x).all() and np.isfinite(y).all() and np.isfinite(yaw).all()
        assert (x >= x_min - margin).all() and (x <= x_max + margin).all()
        assert (y >= y_min - margin).all() and (y <= y_max + margin).all()
        assert (yaw > -np.pi).all() and (yaw <= np.pi).all()
    # Reproducible: the same input gives the same clouds (status_t's timings differ, the clouds may not).
    again = run_offline(executable, tmp_path / "in.lcmlog", tmp_path / "again.lcmlog", *SMALL_FILTER,
                        "--particles-channel", "AERLOC_PARTICLES", "--particles-max", str(most))
    assert again.returncode == 0, again.stderr
    assert [data for channel, data in events if channel == "AERLOC_PARTICLES"] == \
        [event.data for event in lcm.EventLog(str(tmp_path / "again.lcmlog"), "r") if event.channel == "AERLOC_PARTICLES"]


def latlon(x, y):
    """WGS84 (latitude, longitude) of a point of the demo grid's map frame."""
    longitudes, latitudes = transform(read_grid(GRID).crs, "EPSG:4326", [x], [y])
    return latitudes[0], longitudes[0]


def test_prior_at_start_and_from_a_prior_message(executable, tmp_path):
    steps, radius, later = 6, 40.0, 4
    flight = simulate_flight(load_area(REPO_ROOT / "demo"), steps, np.random.default_rng(0))  # image_messages' flight
    images = image_messages(steps)
    events = [(image.utime, "AERLOC_IMAGE", image.encode()) for image in images]
    # A prior_t at the true position of image `later`, between it and the image before.
    prior = aerloc.prior_t()
    prior.utime = images[later].utime - 1
    prior.latitude, prior.longitude = latlon(flight.x[later], flight.y[later])
    prior.radius_m = radius
    prior.has_yaw = False
    events.insert(later, (prior.utime, "AERLOC_PRIOR", prior.encode()))
    write_log(tmp_path / "in.lcmlog", events)
    start = "%.8f,%.8f,%g,%.3f,5" % (*latlon(flight.x[0], flight.y[0]), radius, np.degrees(flight.yaw[0]))
    result = run_offline(executable, tmp_path / "in.lcmlog", tmp_path / "out.lcmlog", *SMALL_FILTER,
                         "--prior", start, "--particles-channel", "AERLOC_PARTICLES")
    assert result.returncode == 0, result.stderr
    assert f"prior of utime {prior.utime} applied before image utime {images[later].utime}" in result.stderr
    clouds = [aerloc.particles_t.decode(event.data) for event in lcm.EventLog(str(tmp_path / "out.lcmlog"), "r")
              if event.channel == "AERLOC_PARTICLES"]
    assert [cloud.utime for cloud in clouds] == [image.utime for image in images]
    # Right after each initialisation the particles lie within the radius, moved by one step
    # (at most the flight's top speed) and its noise; uniform over the grid (the default), most
    # would be hundreds of metres away.
    reach = radius + FlightParameters().speed_max * FlightParameters().step_s + 20.0
    for k in (0, later):
        distance = np.hypot(np.array(clouds[k].x) - flight.x[k], np.array(clouds[k].y) - flight.y[k])
        assert distance.max() < reach, (k, distance.max())
    # The start's yaw: N(yaw, 5°²), moved by one step's yaw noise.
    first_yaw = np.array(clouds[0].yaw)
    assert np.abs(np.angle(np.exp(1j * (first_yaw - flight.yaw[0])))).mean() < np.radians(15)


def test_heading_messages_in_the_log_weigh_the_frames_after_them(executable, tmp_path):
    # A heading_t 10 ms before every image from the third on, at the true yaw + 90°: the
    # particles, uniform in yaw over the demo grid, are drawn to it (a heading the camera cannot
    # confirm; the plumbing, not the filter, is under test). One broken heading is dropped.
    steps = 6
    flight = simulate_flight(load_area(REPO_ROOT / "demo"), steps, np.random.default_rng(0))  # image_messages' flight
    events = []
    for k, image in enumerate(image_messages(steps)):
        if k >= 2:
            heading = aerloc.heading_t()
            heading.utime = image.utime - 10_000
            heading.yaw, heading.yaw_sigma = float(flight.yaw[k] + np.pi / 2), np.radians(2.0)
            events.append((heading.utime, "AERLOC_HEADING", heading.encode()))
        events.append((image.utime, "AERLOC_IMAGE", image.encode()))
    broken = aerloc.heading_t()
    broken.utime, broken.yaw, broken.yaw_sigma = events[0][0] - 1, 0.0, -1.0
    events.insert(0, (broken.utime, "AERLOC_HEADING", broken.encode()))
    write_log(tmp_path / "in.lcmlog", events)
    result = run_offline(executable, tmp_path / "in.lcmlog", tmp_path / "out.lcmlog", *SMALL_FILTER,
                         "--particles-channel", "AERLOC_PARTICLES")
    assert result.returncode == 0, result.stderr
    assert f"frames weighed by a heading {steps - 2}, headings dropped 1" in result.stderr, result.stderr
    clouds = [aerloc.particles_t.decode(event.data) for event in lcm.EventLog(str(tmp_path / "out.lcmlog"), "r")
              if event.channel == "AERLOC_PARTICLES"]
    off = [np.abs(np.angle(np.exp(1j * (np.array(c.yaw) - flight.yaw[k] - np.pi / 2)))) for k, c in enumerate(clouds)]
    assert np.mean(off[1] < np.radians(10)) < 0.2  # before any heading: yaw all round the circle
    assert np.mean(off[-1] < np.radians(10)) > 0.9


def test_a_prior_outside_the_grid_is_refused(executable, tmp_path):
    write_log(tmp_path / "in.lcmlog", [(image.utime, "AERLOC_IMAGE", image.encode()) for image in image_messages(1)])
    result = run_offline(executable, tmp_path / "in.lcmlog", tmp_path / "out.lcmlog", "--prior", "0,0,100")
    assert result.returncode == 1
    assert "--prior: within 100 m of" in result.stderr and "does not reach the grid's area" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out.lcmlog").exists()
