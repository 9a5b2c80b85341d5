"""aerloc_node never confidently wrong, never losing data (issue 15): the issue's reproductions
through the real executable, offline. Output invariants, the stated-scale band, another type on
the image channel, grids it cannot publish from, output files that would destroy something, logs
that lie about their sizes, interruption and a broken stderr pipe."""
import os
import signal
import subprocess
import time
from pathlib import Path

import lcm
import numpy as np
import pytest

from train.evaluation.flights.worker import read_node_log
from train.grid.format import DescriptorGrid, read_grid, write_grid
from train.runtime.messages import aerloc
from train.sim.area import load_area
from train.sim.simulate import image_message, render_camera, simulate_flight

REPO_ROOT = Path(__file__).resolve().parents[2]
GRID = REPO_ROOT / "demo" / "grid.bin"
MODEL = REPO_ROOT / "models" / "image.onnx"
SMALL_FILTER = ["--particles", "2000", "--min-particles", "1000"]
T0 = 1_700_000_000_000_000


def frames(steps, seed=0):
    area = load_area(REPO_ROOT / "demo")
    return render_camera(area, simulate_flight(area, steps, np.random.default_rng(seed)), 115.2, 128)


def write_log(path, payloads, channel="AERLOC_IMAGE"):
    log = lcm.EventLog(str(path), "w", overwrite=True)
    for n, data in enumerate(payloads):
        log.write_event(T0 + n, channel, data)
    log.close()
    return path


def read_log(path):
    """{channel: [decoded messages]} in log order."""
    return {channel: list(by_utime.values()) for channel, by_utime in read_node_log(path).items()}


def node_command(executable, log_in, log_out, *arguments, grid=GRID):
    return [str(executable("aerloc_node")), "--grid", str(grid), "--model", str(MODEL), "--log-in", str(log_in),
            "--log-out", str(log_out), *SMALL_FILTER, *arguments]


def run(executable, log_in, log_out, *arguments, grid=GRID):
    return subprocess.run(node_command(executable, log_in, log_out, *arguments, grid=grid), capture_output=True,
                          text=True, timeout=180)


def assert_pose_invariants(pose, grid_bounds):
    assert np.isfinite([pose.x, pose.y, pose.yaw, pose.latitude, pose.longitude, pose.effective_particles]).all()
    assert abs(pose.latitude) <= 90 and abs(pose.longitude) <= 180
    covariance = np.array(pose.covariance)
    assert np.isfinite(covariance).all()
    assert np.allclose(covariance, covariance.T)
    assert np.linalg.eigvalsh(covariance).min() >= -1e-9 * max(1.0, np.abs(covariance).max())
    if pose.converged:
        (min_x, min_y), (max_x, max_y) = grid_bounds
        assert min_x <= pose.x <= max_x and min_y <= pose.y <= max_y


def demo_grid_bounds():
    grid = read_grid(GRID)
    x0, y0 = grid.origin
    return (x0, y0 - (grid.height - 1) * grid.spacing), (x0 + (grid.width - 1) * grid.spacing, y0)


# --- item 1: the stated scale and the output invariants ---------------------------------------

def test_absurd_scales_are_treated_as_unknown_and_every_output_keeps_the_invariants(executable, tmp_path):
    """The issue's reproduction: metres_per_pixel 1e300 in warm-up gave poses at 1e300 m, NaN
    latitude and converged = true. Now such a frame runs exactly as one of unknown scale."""
    pictures = frames(12)
    absurd = [1e300] * 5 + [float("nan"), float("inf"), float("-inf"), -1.0, 1e-300, 1e300, 1e300]
    logs = {}
    for name, scales in (("absurd", absurd), ("unknown", [0.0] * len(absurd))):
        messages = [image_message(frame, T0 + 1_000_000 * n, scale).encode()
                    for n, (frame, scale) in enumerate(zip(pictures, scales))]
        result = run(executable, write_log(tmp_path / f"{name}.lcmlog", messages), tmp_path / f"{name}_out.lcmlog")
        assert result.returncode == 0, result.stderr
        logs[name] = read_log(tmp_path / f"{name}_out.lcmlog")
        if name == "absurd":
            assert "metres_per_pixel 1e+300: the frame's shorter side would span 1.28e+302 m" in result.stderr
            assert "treated as unknown" in result.stderr
    bounds = demo_grid_bounds()
    for pose in logs["absurd"]["AERLOC_POSE"]:
        assert_pose_invariants(pose, bounds)
    for odometry in logs["absurd"]["AERLOC_ODOMETRY"]:
        assert np.isfinite([odometry.forward, odometry.left, odometry.dyaw]).all()
        assert abs(odometry.forward) < 1000 and abs(odometry.left) < 1000
    assert logs["absurd"]["AERLOC_STATUS"][-1].images_unknown_scale == len(absurd)
    fields = lambda pose: [getattr(pose, name) for name in pose.__slots__ if name != "covariance"]  # noqa: E731
    assert [fields(p) for p in logs["absurd"]["AERLOC_POSE"]] == [fields(p) for p in logs["unknown"]["AERLOC_POSE"]]


def test_a_pose_on_the_image_channel_is_named_as_such(executable, tmp_path):
    pose = aerloc.pose_t()
    pose.latitude, pose.longitude = 40.7, -74.0
    result = run(executable, write_log(tmp_path / "in.lcmlog", [pose.encode()]), tmp_path / "out.lcmlog")
    assert result.returncode == 0, result.stderr
    assert "an aerloc.pose_t message, not an aerloc.image_t (another publisher on this channel?)" in result.stderr
    assert "size field" not in result.stderr


def small_grid(path, width=5, height=5, origin=(583000.0, 4507000.0), spacing=20.0, crs="EPSG:32618"):
    rng = np.random.default_rng(0)
    write_grid(DescriptorGrid(rng.normal(size=(height, width, 8, 16)).astype(np.float32), origin=origin,
                              spacing=spacing, footprint_m=115.2, radius=32.0, input_px=128, crs=crs), path, "float32")
    return path


@pytest.mark.parametrize("grid_args, words", [
    ({"width": 1, "height": 1}, "has 1x1 nodes; a grid needs at least 2x2"),
    ({"crs": "EPSG:4326"}, "it is geographic (degrees)"),  # the UTM numbers labelled degrees
    ({"origin": (-74.02, 40.71), "spacing": 0.001, "crs": "EPSG:4326"}, "it is geographic (degrees)"),
    ({"origin": (583000.0, 9e7)}, "no valid latitude/longitude in its CRS EPSG:32618"),  # 90 000 km north
    ({"crs": "EPSG:2263"}, "not metres"),  # New York State Plane in US feet
])
def test_grids_it_cannot_publish_from_are_refused(executable, tmp_path, grid_args, words):
    grid = small_grid(tmp_path / "grid.bin", **grid_args)
    result = run(executable, write_log(tmp_path / "in.lcmlog", [b"x"], channel="OTHER"), tmp_path / "out.lcmlog",
                 grid=grid)
    assert result.returncode == 1
    assert words in result.stderr and len(result.stderr.strip().splitlines()) == 1, result.stderr


# --- item 4: outputs that would destroy or lie -------------------------------------------------

def one_image_log(path):
    return write_log(path, [image_message(frames(1)[0], T0, 0.9).encode()])


def test_log_out_equal_to_an_input_is_refused_and_the_input_kept(executable, tmp_path):
    log_in = one_image_log(tmp_path / "in.lcmlog")
    before = log_in.read_bytes()
    os.link(log_in, tmp_path / "hard_link.lcmlog")
    grid_copy = tmp_path / "grid.bin"
    grid_copy.write_bytes(GRID.read_bytes())
    for log_out, option in ((log_in, "--log-in"), (tmp_path / "." / "in.lcmlog", "--log-in"),
                            (tmp_path / "hard_link.lcmlog", "--log-in"), (grid_copy, "--grid")):
        result = run(executable, log_in, log_out, grid=grid_copy)
        assert result.returncode == 1, result.stderr
        assert f"is the same file as {option}" in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert log_in.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["grid.bin", "hard_link.lcmlog", "in.lcmlog"]


# Each makes the existing output at a path (the device is /dev/null itself).
NOT_REGULAR = {
    "symlink": lambda path: path.symlink_to(path.parent / "in.lcmlog"),
    "fifo": os.mkfifo,
    "directory": os.mkdir,
}


@pytest.mark.parametrize("kind, words", [("symlink", "a symbolic link"), ("fifo", "a FIFO"),
                                         ("device", "a device"), ("directory", "a directory")])
def test_an_existing_output_that_is_not_a_regular_file_is_refused(executable, tmp_path, kind, words):
    log_in = one_image_log(tmp_path / "in.lcmlog")
    before = log_in.read_bytes()
    target = Path("/dev/null") if kind == "device" else tmp_path / "out.lcmlog"
    if kind in NOT_REGULAR:
        NOT_REGULAR[kind](target)
    result = run(executable, log_in, target)
    assert result.returncode == 1
    assert f"exists and is {words}: refusing to replace it" in result.stderr, result.stderr
    assert log_in.read_bytes() == before  # the symlink's target is the input itself
    assert target.is_symlink() == (kind == "symlink")
    assert not any(".partial." in p.name for p in tmp_path.iterdir())


# --- item 5: logs that lie ---------------------------------------------------------------------

def event_header(number, channel, data_length):
    return (0xEDA1DA01).to_bytes(4, "big") + number.to_bytes(8, "big") + (T0 + number).to_bytes(8, "big") + \
        len(channel).to_bytes(4, "big") + data_length.to_bytes(4, "big", signed=True) + channel


@pytest.mark.parametrize("data_length, words", [(2**31 - 1, "run past the end of the file"),
                                                (-1, "negative data length -1")])
def test_a_log_lying_about_a_data_length_is_refused_before_liblcm_reads_it(executable, tmp_path, data_length, words):
    """The issue's crash: liblcm's reader died with SIGSEGV on such an event."""
    log_in = one_image_log(tmp_path / "in.lcmlog")
    whole = log_in.stat().st_size
    with open(log_in, "ab") as f:
        f.write(event_header(1, b"AERLOC_IMAGE", data_length) + b"\0" * 64)
    result = run(executable, log_in, tmp_path / "out.lcmlog")
    assert result.returncode == 1, result.stderr
    line = result.stderr.strip()
    assert len(line.splitlines()) == 1 and words in line and f"event 1 at byte {whole}" in line
    assert f"truncate -s {whole}" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.lcmlog"]
    subprocess.run(["truncate", "-s", str(whole), str(log_in)], check=True)  # the fix it offers works
    assert run(executable, log_in, tmp_path / "out.lcmlog").returncode == 0


# --- item 6: signals ---------------------------------------------------------------------------

@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupted_run_keeps_its_temporary_name_and_fails(executable, tmp_path, signum):
    pictures = frames(10)
    messages = [image_message(pictures[n % 10], T0 + 100_000 * n, 0.9).encode() for n in range(3000)]
    log_in = write_log(tmp_path / "in.lcmlog", messages)
    log_out = tmp_path / "out.lcmlog"
    node = subprocess.Popen(node_command(executable, log_in, log_out), stderr=subprocess.PIPE, text=True)
    try:
        assert "ready" in node.stderr.readline()
        deadline = time.monotonic() + 60
        partial = tmp_path / f"out.lcmlog.partial.{node.pid}"
        while not (partial.is_file() and partial.stat().st_size > 0) and time.monotonic() < deadline:
            time.sleep(0.05)
        node.send_signal(signum)
        stderr = node.stderr.read()
        node.wait(30)
    finally:
        node.kill()
    assert node.returncode == 128 + signum, stderr
    assert not log_out.exists()
    assert f"interrupted by {signal.Signals(signum).name}" in stderr and str(partial) in stderr
    poses = read_log(partial)["AERLOC_POSE"]
    assert 0 < len(poses) < len(messages)  # a readable, visibly partial log


def test_a_closed_stderr_pipe_does_not_kill_the_node(executable, tmp_path):
    log_in = write_log(tmp_path / "in.lcmlog", [image_message(f, T0 + 1_000_000 * n, float("nan")).encode()
                                                for n, f in enumerate(frames(3))])
    read_end, write_end = os.pipe()
    os.close(read_end)  # every log line now meets EPIPE (SIGPIPE unless ignored)
    try:
        result = subprocess.run(node_command(executable, log_in, tmp_path / "out.lcmlog"), stderr=write_end,
                                timeout=120)
    finally:
        os.close(write_end)
    assert result.returncode == 0
    assert len(read_log(tmp_path / "out.lcmlog")["AERLOC_POSE"]) == 3
