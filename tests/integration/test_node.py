"""aerloc_node's contract at its edges: options, bad files, no multicast route, bad messages."""
import math
import subprocess
import time
from pathlib import Path

import lcm
import numpy as np
import onnx
import pytest
import yaml

from train.grid.format import DescriptorGrid, write_grid
from train.runtime.messages import aerloc
from train.runtime.node import start_node
from train.sim.area import load_area
from train.sim.simulate import image_message, render_camera, simulate_flight

REPO_ROOT = Path(__file__).resolve().parents[2]
GRID = REPO_ROOT / "demo" / "grid.bin"
MODEL = REPO_ROOT / "models" / "image.onnx"
TINY_MODEL = REPO_ROOT / "tests" / "cpp" / "data" / "tiny_embedder.onnx"  # 64 px in, 16-D out, no metadata
MAP_SHA = "ab" * 32


def run_node(executable, *arguments, timeout=30):
    return subprocess.run([str(executable("aerloc_node")), *arguments], capture_output=True, text=True,
                          timeout=timeout)


def test_help_documents_every_option(executable):
    result = run_node(executable, "--help")
    assert result.returncode == 0
    for option in ("--grid", "--model", "--particles", "--seed", "--lcm-url", "--image-channel", "--pose-channel"):
        assert option in result.stdout


@pytest.mark.parametrize("arguments, code, words", [
    (["--grid", str(GRID), "--no-such-option"], 2, "--no-such-option"),
    (["--grid", str(GRID), "--particles", "many"], 2, "--particles"),
    (["--grid", "/nonexistent/area.bin"], 1, "/nonexistent/area.bin"),
    (["--grid", str(GRID), "--model", "/nonexistent/image.onnx"], 1, "/nonexistent/image.onnx"),
])
def test_bad_arguments_are_one_line_errors(executable, arguments, code, words):
    result = run_node(executable, *arguments)
    assert result.returncode == code
    assert words in result.stderr and len(result.stderr.strip().splitlines()) <= 2  # error + usage hint


def test_corrupt_grid_is_rejected(executable, tmp_path):
    raw = bytearray(GRID.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    (tmp_path / "bad.bin").write_bytes(bytes(raw))
    result = run_node(executable, "--grid", str(tmp_path / "bad.bin"))
    assert result.returncode == 1 and "crc32 mismatch" in result.stderr


def test_missing_multicast_route_is_reported(executable):
    # A fresh network namespace without the route, like a host that was never configured.
    result = subprocess.run(["unshare", "-rn", str(executable("aerloc_node")), "--grid", str(GRID)],
                            capture_output=True, text=True, timeout=30)
    assert result.returncode == 1 and "no route to multicast group" in result.stderr


def malformed_images():
    short = image_message(np.zeros((64, 64, 3), np.uint8), 2, 0.9)
    short.data = short.data[:-10]
    short.size = len(short.data)
    unknown = image_message(np.zeros((64, 64, 3), np.uint8), 3, 0.9)
    unknown.encoding = 42
    empty = image_message(np.zeros((0, 0, 3), np.uint8), 4, 0.9)
    lying = image_message(np.zeros((64, 64, 3), np.uint8), 5, 0.9)
    lying.width = 65  # size no longer matches width × height × 3
    return [short, unknown, empty, lying]


def test_bad_messages_are_dropped_and_good_ones_answered(executable, lcm_network):
    area = load_area(REPO_ROOT / "demo")
    frames = render_camera(area, simulate_flight(area, 3, np.random.default_rng(0)), 115.2, 128)
    node, log = start_node([str(executable("aerloc_node")), "--grid", str(GRID), "--model", str(MODEL),
                            "--lcm-url", lcm_network, "--particles", "2000", "--min-particles", "1000"])
    connection = lcm.LCM(lcm_network)
    poses, statuses = [], []
    connection.subscribe("AERLOC_POSE", lambda _, data: poses.append(aerloc.pose_t.decode(data)))
    connection.subscribe("AERLOC_STATUS", lambda _, data: statuses.append(aerloc.status_t.decode(data)))
    try:
        for message in malformed_images():
            connection.publish("AERLOC_IMAGE", message.encode())
        for step, frame in enumerate(frames):
            connection.publish("AERLOC_IMAGE", image_message(frame, 100 + step, 0.9).encode())
            time.sleep(0.05)
        deadline = time.monotonic() + 20
        while len(poses) < len(frames) and time.monotonic() < deadline:
            connection.handle_timeout(100)
        connection.handle_timeout(300)
        assert node.poll() is None, "node died: " + "".join(log)
    finally:
        node.terminate()
        node.wait(10)
    assert [pose.utime for pose in poses] == [100, 101, 102]
    assert statuses[-1].images_dropped == 4 and statuses[-1].images_processed == 3
    assert node.returncode == 0


def tiny_model_with_metadata(tmp_path, **overrides):
    """The tiny test model carrying the export's metadata (docs/model_format.md)."""
    props = {"aerloc.branch": "image", "aerloc.input_px": "64", "aerloc.embedding_dim": "16",
             "aerloc.footprint_m": "115.2", "aerloc.metres_per_pixel": "1.8", "aerloc.radius": "32",
             "aerloc.map_model_sha256": MAP_SHA, **overrides}
    model = onnx.load(str(TINY_MODEL))
    onnx.helper.set_model_props(model, props)
    path = tmp_path / "image.onnx"
    onnx.save(model, str(path))
    return path


def small_grid(tmp_path, dim=16, footprint_m=115.2, model_hash=MAP_SHA, dtype="float32"):
    rng = np.random.default_rng(0)
    grid = DescriptorGrid(rng.normal(size=(5, 5, 8, dim)).astype(np.float32), origin=(583000.0, 4507000.0),
                          spacing=20.0, footprint_m=footprint_m, radius=32.0, input_px=64, crs="EPSG:32618",
                          model_hash=model_hash)
    path = tmp_path / "grid.bin"
    write_grid(grid, path, dtype)
    return path


def one_event_log(tmp_path):
    """An LCM log with no images (one event on another channel): the node starts and ends at once."""
    path = tmp_path / "in.lcmlog"
    log = lcm.EventLog(str(path), "w", overwrite=True)
    log.write_event(0, "OTHER", b"x")
    log.close()
    return path


@pytest.mark.parametrize("dtype", ["float32", "float16", "int8", "int4"])
def test_matching_grid_and_model_start_and_report_the_load_time(executable, tmp_path, dtype):
    result = run_node(executable, "--grid", str(small_grid(tmp_path, dtype=dtype)),
                      "--model", str(tiny_model_with_metadata(tmp_path)),
                      "--log-in", str(one_event_log(tmp_path)), "--log-out", str(tmp_path / "out.lcmlog"))
    assert result.returncode == 0, result.stderr
    assert f"{dtype}, loaded in " in result.stderr and " ms" in result.stderr


@pytest.mark.parametrize("grid_args, model_args, words", [
    ({"dim": 8}, {}, ["8-D descriptors", "16-D"]),
    ({"model_hash": "cd" * 32}, {}, ["made by another map model", "python -m train.grid", "cd" * 32, MAP_SHA]),
    ({"footprint_m": 100.0}, {}, ["100 m crops", "115.2 m"]),
    ({}, {"aerloc.footprint_m": "230.4"}, ["115.2 m crops", "230.4 m"]),
])
def test_grid_made_for_another_model_is_refused(executable, tmp_path, grid_args, model_args, words):
    grid = small_grid(tmp_path, **grid_args)
    result = run_node(executable, "--grid", str(grid), "--model", str(tiny_model_with_metadata(tmp_path, **model_args)))
    assert result.returncode == 1
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert str(grid) in result.stderr
    for word in words:
        assert word in result.stderr, result.stderr


def test_undeclared_facts_are_not_checked(executable, tmp_path):
    """A grid without a model hash is accepted; a model without metadata is checked by its output."""
    result = run_node(executable, "--grid", str(small_grid(tmp_path, model_hash="")),
                      "--model", str(tiny_model_with_metadata(tmp_path)),
                      "--log-in", str(one_event_log(tmp_path)), "--log-out", str(tmp_path / "out.lcmlog"))
    assert result.returncode == 0, result.stderr
    result = run_node(executable, "--grid", str(small_grid(tmp_path, dim=8)), "--model", str(TINY_MODEL))
    assert result.returncode == 1 and "produced 16 values, expected 8" in result.stderr


def test_bad_model_metadata_is_a_one_line_error(executable, tmp_path):
    model = tiny_model_with_metadata(tmp_path, **{"aerloc.input_px": "sixty-four"})
    result = run_node(executable, "--grid", str(small_grid(tmp_path)), "--model", str(model))
    assert result.returncode == 1 and len(result.stderr.strip().splitlines()) == 1
    assert "aerloc.input_px" in result.stderr and str(model) in result.stderr


# --- issue 8: bad input is logged, dropped or handled, counted in status_t, never a crash ------

def raw_image(utime, width=64, height=64, encoding=0, mpp=0.9, data=None, size=None):
    message = aerloc.image_t()
    message.utime, message.width, message.height, message.encoding = utime, width, height, encoding
    message.metres_per_pixel = mpp
    channels = 1 if encoding == 0 else 3
    message.data = bytes(width * height * channels) if data is None else data
    message.size = len(message.data) if size is None else size
    return message


def decoder_bomb(utime, size=2**31 - 1):
    """lcm-gen's decoder resizes the data to the size field before checking it against the
    message (fuzz finding, docs/reliability.md): 2^31 - 1 allocates 2 GB, -1 throws
    std::length_error out of LCM's dispatch, which used to terminate the node."""
    raw = bytearray(raw_image(utime, 4, 4).encode())
    raw[36:40] = size.to_bytes(4, "big", signed=True)
    return bytes(raw)


def read_output(path):
    types = {"AERLOC_POSE": aerloc.pose_t, "AERLOC_ODOMETRY": aerloc.odometry_t, "AERLOC_STATUS": aerloc.status_t}
    out = {channel: [] for channel in types}
    for event in lcm.EventLog(str(path), "r"):
        out[event.channel].append(types[event.channel].decode(event.data))
    return out


def test_every_kind_of_bad_image_is_dropped_or_handled_and_counted(executable, tmp_path):
    area = load_area(REPO_ROOT / "demo")
    frames = render_camera(area, simulate_flight(area, 4, np.random.default_rng(0)), 115.2, 128)
    good = [image_message(frame, 1000 + 10 * step, 0.9) for step, frame in enumerate(frames)]
    grey = np.full((128, 128, 3), 128, np.uint8)  # fog / water: no texture at all
    events = [
        good[0].encode(),
        raw_image(1001, width=0).encode(),                       # wrong dimensions
        raw_image(1002, width=-5, height=3, data=b"").encode(),  # negative dimensions, empty data
        raw_image(1003, encoding=7).encode(),                     # unknown encoding
        raw_image(1004, data=b"").encode(),                       # empty data
        raw_image(1005, width=64, height=64, data=bytes(100)).encode(),  # size != w*h*channels
        raw_image(1006, width=5000, height=5000, data=b"").encode(),     # too large, no data
        decoder_bomb(1007),                                       # size field claims 2 GB
        decoder_bomb(1008, size=-1),                              # negative size field
        b"\x00" * 3,                                              # not an LCM message at all
        b"\xff" * 64,                                             # wrong fingerprint
        good[1].encode(),
        image_message(frames[1], 1010, 0.9).encode(),             # repeated utime
        image_message(frames[1], 995, 0.9).encode(),              # utime backwards
        image_message(grey, 1020, 0.9).encode(),                  # textureless: predict only
        image_message(grey, 1021, 0.9).encode(),
        image_message(frames[2], 1030, float("nan")).encode(),    # unknown scale: handled
        image_message(frames[3], 1040, float("inf")).encode(),
        image_message(frames[3], 1050, -1.0).encode(),
    ]
    log = lcm.EventLog(str(tmp_path / "in.lcmlog"), "w", overwrite=True)
    for n, data in enumerate(events):
        log.write_event(n, "AERLOC_IMAGE", data)
    log.close()
    result = run_node(executable, "--grid", str(GRID), "--model", str(MODEL), "--particles", "2000",
                      "--min-particles", "1000", "--log-in", str(tmp_path / "in.lcmlog"),
                      "--log-out", str(tmp_path / "out.lcmlog"))
    assert result.returncode == 0, result.stderr
    for words in ("bad size 0x64", "unknown encoding 7", "size 100 != width*height*channels 4096",
                  "image too large: 5000x5000", "size field 2147483647 disagrees", "size field -1 disagrees", "message too short",
                  "utime 1010 is not after the last accepted image's 1010", "utime 995 is not after",
                  "metres_per_pixel nan: not a positive finite number; treated as unknown",
                  "not an aerloc.image_t (fingerprint 0xffffffffffffffff)"):
        assert words in result.stderr, words
    out = read_output(tmp_path / "out.lcmlog")
    processed = [1000, 1010, 1020, 1021, 1030, 1040, 1050]
    assert [pose.utime for pose in out["AERLOC_POSE"]] == processed
    status = out["AERLOC_STATUS"][-1]
    assert status.images_received == len(events)
    assert status.images_processed == len(processed)
    assert status.images_dropped == len(events) - len(processed) == 12
    assert status.images_out_of_order == 2
    assert status.images_unknown_scale == 3
    assert status.updates_skipped == 2
    odometry = {o.utime: o for o in out["AERLOC_ODOMETRY"]}
    assert not odometry[1020].valid and not odometry[1021].valid  # odometry reports the failure
    by_utime = {s.utime: s for s in out["AERLOC_STATUS"]}
    assert by_utime[1020].average_likelihood == 0.0  # no update on a blank frame
    for pose in out["AERLOC_POSE"]:
        assert all(np.isfinite([pose.x, pose.y, pose.yaw, pose.latitude, pose.longitude]))
        assert np.isfinite(np.array(pose.covariance)).all()


@pytest.mark.parametrize("arguments, words", [
    (["--recovery", "maybe"], "--recovery"),
    (["--recovery-alpha-slow", "0.5", "--recovery-alpha-fast", "0.1"], "alpha-slow must be below"),
    (["--recovery-tolerance", "2"], "--recovery-tolerance"),
    (["--max-image-pixels", "0"], "--max-image-pixels"),
])
def test_bad_reliability_options_are_usage_errors(executable, arguments, words):
    result = run_node(executable, "--grid", str(GRID), *arguments)
    assert result.returncode == 2 and words in result.stderr


def test_help_documents_the_reliability_options(executable):
    out = run_node(executable, "--help").stdout
    for option in ("--recovery ", "--recovery-alpha-slow", "--recovery-alpha-fast", "--recovery-tolerance",
                   "--recovery-max-fraction", "--min-texture-std", "--max-image-pixels", "--process-all"):
        assert option in out, option


def test_recovery_off_reports_but_never_injects(executable, tmp_path):
    """With --recovery off the monitor is still reported, nothing is injected."""
    area = load_area(REPO_ROOT / "demo")
    frames = render_camera(area, simulate_flight(area, 30, np.random.default_rng(3)), 115.2, 128)
    log = lcm.EventLog(str(tmp_path / "in.lcmlog"), "w", overwrite=True)
    for step, frame in enumerate(frames):
        log.write_event(step, "AERLOC_IMAGE", image_message(frame, 1000 + step, 0.9).encode())
    log.close()
    result = run_node(executable, "--grid", str(GRID), "--model", str(MODEL), "--particles", "2000",
                      "--recovery", "off", "--log-in", str(tmp_path / "in.lcmlog"), "--log-out", str(tmp_path / "out.lcmlog"))
    assert result.returncode == 0, result.stderr
    statuses = read_output(tmp_path / "out.lcmlog")["AERLOC_STATUS"]
    assert all(s.particles_injected == 0 and not s.recovering for s in statuses)
    # The calibrated likelihood is a ratio, exp(exponent · LLR(z)): its average lies between the
    # table's floor and its top (models/likelihood.yaml).
    table = yaml.safe_load((MODEL.parent / "likelihood.yaml").read_text())
    low, high = (math.exp(table["exponent"] * f(table["log_likelihood_ratio"])) for f in (min, max))
    assert all(low <= s.average_likelihood <= high for s in statuses)
