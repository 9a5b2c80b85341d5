"""The live view as a person sees it: a flight localised by aerloc_node, replayed over LCM into
train.live_view, looked at by headless Chromium part way through, and the screenshot checked for
the particle cloud and the estimate where the node put them.

The replay is in lockstep: the test publishes the node's messages up to one image, waits until
the view has them, and only then takes the screenshot, so a loaded machine changes nothing."""
import json
import os
import re
import subprocess
import sys
import time
import urllib.request
from io import BytesIO
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

REPO_ROOT = Path(__file__).resolve().parents[2]
DEMO = REPO_ROOT / "demo"
STEPS = 60
SHOT_STEP = 45                      # the image whose cloud the screenshot must show
PARTICLES_MAX = 1500
WINDOW = (1200, 800)
PANEL_PX = 280                      # live_view_page/view.css --panel: the map canvas is the rest
PARTICLE_RGB = (255, 0, 200)        # view.css --particle
ESTIMATE_RGB = (255, 0, 0)          # view.css --estimate
TRUTH_RGB = (20, 20, 20)            # view.css --truth
HALO_RGB = (255, 255, 255)          # view.js: under the ellipse and the marker
COLOUR_TOLERANCE = 40               # per channel: no pixel of demo/map.jpg comes this close to the first two


def flight_with_particles(node: Path, tmp_path: Path) -> tuple[Path, Path]:
    """A simulated flight over the demo area and the node's offline answer to it, particles included."""
    env = dict(os.environ, PYTHONPATH=str(REPO_ROOT / "python"))
    truth, images, poses = tmp_path / "truth.csv", tmp_path / "images.lcmlog", tmp_path / "poses.lcmlog"
    subprocess.run([sys.executable, "-m", "train.simulate", "--area", str(DEMO), "--steps", str(STEPS), "--seed", "3",
                    "--truth", str(truth), "--log-out", str(images)], check=True, env=env, timeout=300)
    subprocess.run([str(node), "--grid", str(DEMO / "grid.bin"), "--model", str(REPO_ROOT / "models" / "image.onnx"),
                    "--log-in", str(images), "--log-out", str(poses), "--particles-channel", "AERLOC_PARTICLES",
                    "--particles-max", str(PARTICLES_MAX)], check=True, timeout=300, capture_output=True)
    return truth, poses


def start_view(lcm_url: str, truth: Path) -> tuple[subprocess.Popen, str]:
    view = subprocess.Popen([sys.executable, "-m", "train.live_view", "--area", str(DEMO), "--truth", str(truth),
                             "--lcm-url", lcm_url, "--host", "127.0.0.1", "--port", "0"],
                            stderr=subprocess.PIPE, text=True, env=dict(os.environ, PYTHONPATH=str(REPO_ROOT / "python")))
    line = view.stderr.readline()
    match = re.search(r"http://localhost:(\d+)/", line)
    if not match:
        view.kill()
        pytest.fail(f"train.live_view did not start: {line}{view.stderr.read()}")
    return view, f"http://127.0.0.1:{match.group(1)}/"


def get_json(url: str) -> dict:
    with urllib.request.urlopen(url, timeout=30) as response:
        return json.load(response)


def wait_for(url: str, condition, timeout_s: float = 120.0) -> dict:
    deadline = time.monotonic() + timeout_s
    while True:
        state = get_json(url + "state.json")
        if condition(state):
            return state
        if time.monotonic() > deadline:
            pytest.fail(f"the view did not reach the expected state in {timeout_s:g} s: {str(state)[:300]}")
        time.sleep(0.02)


def near_colour(pixels: np.ndarray, rgb, tolerance: int = COLOUR_TOLERANCE) -> np.ndarray:
    return np.all(np.abs(pixels.astype(int) - np.array(rgb)) <= tolerance, axis=-1)


def test_screenshot_during_a_replayed_flight_shows_the_cloud(executable, lcm_network, tmp_path):
    import lcm

    from train.messages import aerloc
    from train.page_screenshot import find_browser, screenshot

    try:
        find_browser()
    except FileNotFoundError as error:
        pytest.fail(f"{error} (scripts/install.sh installs it)")  # never a skip: CI must run this
    truth, poses = flight_with_particles(executable("aerloc_node"), tmp_path)
    events = list(lcm.EventLog(str(poses), "r"))
    clouds = {message.utime: message for message in
              (aerloc.particles_t.decode(event.data) for event in events if event.channel == "AERLOC_PARTICLES")}
    estimates = {message.utime: message for message in
                 (aerloc.pose_t.decode(event.data) for event in events if event.channel == "AERLOC_POSE")}
    assert len(clouds) == len(estimates) == STEPS, "the node publishes one particles_t per pose"
    utimes = sorted(estimates)
    shot_utime = utimes[SHOT_STEP]
    cloud, estimate = clouds[shot_utime], estimates[shot_utime]
    assert 0 < cloud.count <= PARTICLES_MAX and cloud.total == estimate.particles

    view, url = start_view(lcm_network, truth)
    try:
        config = get_json(url + "config.json")
        replay = Replay(lcm.LCM(lcm_network), url, aerloc)
        # The replay, image by image, up to the image of the screenshot.
        state = replay.until(events, shot_utime)
        png = screenshot(url, f"window.aerlocView && window.aerlocView.map && "
                              f"window.aerlocView.particlesUtime === {shot_utime}", *WINDOW)
        (tmp_path / "live_view.png").write_bytes(png)
        # The rest of the flight: the view keeps up to the last image.
        final = replay.until(events, utimes[-1])
    finally:
        view.terminate()
        view.wait(timeout=30)

    # The state the page drew: the cloud and the estimate of that image, the truth beside them.
    assert len(state["particles"]["e"]) == cloud.count
    assert state["pose"]["truth"] is not None and state["pose"]["error_m"] >= 0
    assert len(state["tracks"]["truth"]) > 1 and len(state["tracks"]["odometry"]) > 1
    assert len(final["tracks"]["estimate"]) >= len(state["tracks"]["estimate"])

    # Where the page must have drawn them: the map fitted to the canvas, north up.
    pixels = np.asarray(Image.open(BytesIO(png)).convert("RGB"))
    assert pixels.shape == (WINDOW[1], WINDOW[0], 3)
    width, height = WINDOW[0] - PANEL_PX, WINDOW[1]
    scale = min(width / config["width_m"], height / config["height_m"])

    def screen(x, y):
        e, n = np.asarray(x) - config["x0"], np.asarray(y) - config["y0"]
        return width / 2 + (e - config["width_m"] / 2) * scale, height / 2 - (n + config["height_m"] / 2) * scale

    columns, rows = screen(np.array(cloud.x), np.array(cloud.y))
    columns, rows = np.round(columns).astype(int), np.round(rows).astype(int)
    particle = near_colour(pixels[:, :width], PARTICLE_RGB)  # the map canvas (the panel's legend has a swatch)
    expected = np.zeros(particle.shape, bool)
    for dc in range(-3, 3):
        for dr in range(-3, 3):
            inside = (rows + dr >= 0) & (rows + dr < height) & (columns + dc >= 0) & (columns + dc < width)
            expected[rows[inside] + dr, columns[inside] + dc] = True
    # Each particle's 2×2 square shows, unless what the page draws over the cloud covers it: the
    # truth's ring, the 2σ ellipse and the estimate's marker, on their white halo.
    canvas = pixels[:, :width]
    drawn_over = (near_colour(canvas, ESTIMATE_RGB) | near_colour(canvas, TRUTH_RGB)
                  | near_colour(canvas, HALO_RGB, tolerance=3))
    squares = [np.s_[r - 1:r + 1, c - 1:c + 1] for r, c in zip(rows, columns) if 1 <= r < height and 1 <= c < width]
    shown = np.array([particle[square].any() for square in squares])
    covered = np.array([drawn_over[square].any() for square in squares]) & ~shown
    assert (~covered).sum() >= 0.2 * len(squares), "the cloud is hidden under the estimate: test another image"
    assert shown[~covered].mean() > 0.9, f"only {shown[~covered].mean():.0%} of the uncovered particles show"
    # ... and nothing of the particle colour elsewhere: the cloud is where the node put it.
    stray = particle & ~expected
    assert stray.sum() <= 0.01 * particle.sum(), f"{stray.sum()} particle-coloured pixels away from the cloud"
    # The estimate's marker (a filled disc, radius 5 px) at the pose.
    column, row = (int(round(v)) for v in screen(estimate.x, estimate.y))
    marker = near_colour(pixels[max(row - 4, 0):row + 5, max(column - 4, 0):column + 5], ESTIMATE_RGB)
    assert marker.sum() >= 30, f"no estimate marker at ({column}, {row})"


class Replay:
    """Publishes a log's events one image at a time, each time waiting until the view has handled
    every message of that image (its state's message count): UDP multicast drops what a burst
    overflows, and a loaded machine must not change what the view shows."""

    def __init__(self, publisher, url: str, aerloc):
        self.publisher, self.url = publisher, url
        self.types = {"AERLOC_POSE": aerloc.pose_t, "AERLOC_ODOMETRY": aerloc.odometry_t,
                      "AERLOC_STATUS": aerloc.status_t, "AERLOC_PARTICLES": aerloc.particles_t}
        self.next = 0
        self.handled = 0  # messages on the channels the view subscribes to (not status)

    def until(self, events, last_utime: int) -> dict:
        state = None
        while self.next < len(events):
            utime = self.types[events[self.next].channel].decode(events[self.next].data).utime
            if utime > last_utime:
                break
            image = []
            while self.next < len(events) and self.types[events[self.next].channel].decode(events[self.next].data).utime == utime:
                image.append(events[self.next])
                self.next += 1
            for event in image:
                self.publisher.publish(event.channel, event.data)
            self.handled += sum(event.channel != "AERLOC_STATUS" for event in image)
            state = wait_for(self.url, lambda s: s["messages"] == self.handled)
        return state
