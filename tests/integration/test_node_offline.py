"""aerloc_node's offline mode: an LCM log of camera frames in, an LCM log of its output out."""
import dataclasses
import shutil
import signal
import subprocess
import time
from pathlib import Path

import lcm
import numpy as np
import pytest

from train.core.geometry import GeoTransform
from train.runtime.messages import aerloc
from train.sim.area import load_area
from train.sim.simulate import image_message, render_camera, simulate_flight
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


@pytest.mark.skipif(shutil.which("lcm-logger") is None or shutil.which("lcm-logplayer") is None,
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
    # The particles stay on the demo area (the terrain models weigh them, off-map ones die out).
    area = load_area(REPO_ROOT / "demo")
    width_m, height_m = area.size_m
    x0, y0 = area.transform.x0, area.transform.y0
    for pose in run["AERLOC_POSE"]:
        assert x0 - 100 < pose.x < x0 + width_m + 100 and y0 - height_m - 100 < pose.y < y0 + 100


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
