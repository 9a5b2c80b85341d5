"""Load test of aerloc_node (docs/reliability.md): overload, oversized messages, a long run.

Run inside the private network namespace (LCM multicast needs a route):

    scripts/in_netns.sh .venv/bin/python bench/load_test.py                 # both phases
    scripts/in_netns.sh .venv/bin/python bench/load_test.py --phase burst --seconds 20
    .venv/bin/python bench/load_test.py --phase long --frames 3600          # offline, no network

burst: a live node; camera frames at 10x the demo's rate (100 Hz instead of 10 Hz) with
       `utime` = the wall clock at publication, interleaved with oversized messages (a frame
       above --max-image-pixels, and 40-byte "decoder bombs" whose size field claims 2 GB).
       The node must answer the newest frame and count the rest as stale, count the bad ones
       as dropped, keep its RSS flat and its latency (image utime -> pose receipt) bounded.
long:  an hour of frames at 1 Hz simulated time (3600 frames, a simulated flight) through the
       offline mode as fast as the node takes them; RSS sampled from /proc while it runs.
Prints: messages per second handled, drops, peak RSS, p50/p99 latency.
"""
from __future__ import annotations

import argparse
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "python"))
from train.sim.area import load_area  # noqa: E402
from train.runtime.messages import aerloc  # noqa: E402
from train.runtime.node import start_node as start_node_command  # noqa: E402
from train.sim.simulate import image_message, render_camera, simulate_flight, step_utimes, write_image_log  # noqa: E402

NODE = ROOT / "build" / "aerloc_node"
GRID = ROOT / "demo" / "grid.bin"
MODEL = ROOT / "models" / "image.onnx"
FOOTPRINT_M, IMAGE_PX = 115.2, 128
URL = "udpm://239.255.76.67:7667?ttl=0"


def rss_mb(pid: int) -> float:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except FileNotFoundError:
        pass
    return float("nan")


class RssSampler(threading.Thread):
    def __init__(self, pid: int, period_s: float = 0.2):
        super().__init__(daemon=True)
        self.pid, self.period_s, self.samples, self.stop = pid, period_s, [], threading.Event()

    def run(self):
        while not self.stop.is_set():
            value = rss_mb(self.pid)
            if value == value:
                self.samples.append((time.monotonic(), value))
            self.stop.wait(self.period_s)


def flight_frames(steps: int, seed: int = 0):
    area = load_area(ROOT / "demo")
    flight = simulate_flight(area, steps, np.random.default_rng(seed))
    frames = render_camera(area, flight, FOOTPRINT_M, IMAGE_PX)
    return frames, FOOTPRINT_M * flight.scale / IMAGE_PX


def decoder_bomb(utime: int) -> bytes:
    """A 4x4 GRAY8 image whose size field says 2^31 - 1 bytes but which carries 16."""
    message = aerloc.image_t()
    message.utime, message.width, message.height, message.encoding = utime, 4, 4, 0
    message.metres_per_pixel, message.data = 0.9, bytes(16)
    message.size = 16
    raw = bytearray(message.encode())
    struct.pack_into(">i", raw, 8 + 8 + 12 + 8, 2**31 - 1)
    return bytes(raw)


def oversized(utime: int, side: int) -> bytes:
    message = aerloc.image_t()
    message.utime, message.width, message.height, message.encoding = utime, side, side, 0
    message.metres_per_pixel, message.data = 0.9, bytes(side * side)
    message.size = side * side
    return message.encode()


def percentile(values, q):
    return float(np.percentile(values, q)) if len(values) else float("nan")


def start_node(arguments, url=URL):
    return start_node_command([str(NODE), "--grid", str(GRID), "--model", str(MODEL), "--lcm-url", url, *arguments])


def burst(seconds: float, rate_hz: float, oversized_every: int, particles: int, oversize_side: int = 2100,
          frames=None, mpp=None, verbose=True):
    """Returns the figures of the live overload phase as a dict."""
    import lcm

    if frames is None:
        frames, mpp = flight_frames(200)
    node, log = start_node(["--particles", str(particles), "--min-particles", str(max(1, particles // 4)),
                            "--max-image-pixels", str(2048 * 2048)])
    sampler = RssSampler(node.pid)
    sampler.start()
    connection = lcm.LCM(URL)
    poses, statuses = [], []
    lock = threading.Lock()

    def on_pose(_, data):
        pose = aerloc.pose_t.decode(data)
        with lock:
            poses.append((pose.utime, time.time() * 1e6))

    connection.subscribe("AERLOC_POSE", on_pose)
    connection.subscribe("AERLOC_STATUS", lambda _, data: statuses.append(aerloc.status_t.decode(data)))
    stop = threading.Event()

    def listen():
        while not stop.is_set():
            connection.handle_timeout(50)

    listener = threading.Thread(target=listen, daemon=True)
    listener.start()
    sent_images, sent_bad, last_utime = 0, 0, 0
    t0 = time.monotonic()
    period = 1.0 / rate_hz
    next_time = t0
    n = 0
    baseline_rss = rss_mb(node.pid)
    while time.monotonic() - t0 < seconds:
        utime = int(time.time() * 1e6)
        if oversized_every and n % oversized_every == oversized_every - 1:
            connection.publish("AERLOC_IMAGE", decoder_bomb(utime) if (n // oversized_every) % 2 else oversized(utime, oversize_side))
            sent_bad += 1
        else:
            frame = frames[sent_images % len(frames)]
            connection.publish("AERLOC_IMAGE", image_message(frame, utime, float(mpp[sent_images % len(frames)])).encode())
            sent_images += 1
            last_utime = utime
        n += 1
        next_time += period
        delay = next_time - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    elapsed = time.monotonic() - t0
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline:
        with lock:
            if poses and poses[-1][0] == last_utime:
                break
        time.sleep(0.05)
    time.sleep(0.3)
    stop.set()
    listener.join(2)
    sampler.stop.set()
    sampler.join(2)
    alive = node.poll() is None
    node.terminate()
    node.wait(10)
    latencies_ms = [(received - utime) / 1000.0 for utime, received in poses]
    status = statuses[-1] if statuses else None
    rss = [value for _, value in sampler.samples]
    figures = {
        "seconds": elapsed, "sent_images": sent_images, "sent_bad": sent_bad,
        "offered_hz": (sent_images + sent_bad) / elapsed, "poses": len(poses),
        "handled_per_s": len(poses) / elapsed,
        "received": status.images_received if status else 0,
        "processed": status.images_processed if status else 0,
        "stale": status.images_stale if status else 0,
        "dropped": status.images_dropped if status else 0,
        "newest_answered": bool(poses) and poses[-1][0] == last_utime,
        "latency_p50_ms": percentile(latencies_ms, 50), "latency_p99_ms": percentile(latencies_ms, 99),
        "latency_max_ms": max(latencies_ms) if latencies_ms else float("nan"),
        "rss_start_mb": baseline_rss, "rss_peak_mb": max(rss) if rss else float("nan"),
        "rss_end_mb": rss[-1] if rss else float("nan"), "alive": alive, "exit_code": node.returncode,
        "log": log,
    }
    if verbose:
        print(f"burst: {elapsed:.1f} s, offered {figures['offered_hz']:.0f} msg/s ({sent_images} frames at "
              f"{rate_hz:g} Hz = {rate_hz / 10:g}x the demo rate, {sent_bad} oversized), {particles} particles")
        print(f"  handled {figures['handled_per_s']:.1f} frames/s ({figures['processed']} processed), "
              f"stale {figures['stale']}, dropped {figures['dropped']}, received {figures['received']}")
        print(f"  newest frame answered: {figures['newest_answered']}; latency utime->pose p50 "
              f"{figures['latency_p50_ms']:.1f} ms, p99 {figures['latency_p99_ms']:.1f} ms, "
              f"max {figures['latency_max_ms']:.1f} ms")
        print(f"  RSS start {baseline_rss:.1f} MB, peak {figures['rss_peak_mb']:.1f} MB, end "
              f"{figures['rss_end_mb']:.1f} MB; node alive at the end: {alive}, exit {node.returncode}")
    return figures


def long_run(frames_count: int, particles: int, verbose=True):
    """An hour of 1 Hz frames through the offline mode; RSS sampled every 0.5 s."""
    with tempfile.TemporaryDirectory(prefix="aerloc_load_") as tmp:
        tmp = Path(tmp)
        t = time.monotonic()
        frames, mpp = flight_frames(frames_count, seed=1)
        utimes = step_utimes(len(frames))
        write_image_log(tmp / "in.lcmlog", frames, utimes, mpp)
        prep_s = time.monotonic() - t
        node = subprocess.Popen([str(NODE), "--grid", str(GRID), "--model", str(MODEL), "--particles", str(particles),
                                 "--log-in", str(tmp / "in.lcmlog"), "--log-out", str(tmp / "out.lcmlog")],
                                stderr=subprocess.PIPE, text=True)
        sampler = RssSampler(node.pid, 0.5)
        sampler.start()
        t0 = time.monotonic()
        _, err = node.communicate()
        elapsed = time.monotonic() - t0
        sampler.stop.set()
        sampler.join(2)
        import lcm

        poses = sum(1 for event in lcm.EventLog(str(tmp / "out.lcmlog"), "r") if event.channel == "AERLOC_POSE")
    rss = [value for _, value in sampler.samples]
    tenth = max(1, len(rss) // 10)
    figures = {"frames": len(frames), "poses": poses, "seconds": elapsed, "per_s": poses / elapsed,
               "rss_first_tenth_mb": max(rss[:tenth]) if rss else float("nan"),
               "rss_last_tenth_mb": max(rss[-tenth:]) if rss else float("nan"),
               "rss_peak_mb": max(rss) if rss else float("nan"), "exit_code": node.returncode,
               "summary": err.strip().splitlines()[-1] if err.strip() else ""}
    if verbose:
        print(f"long: {len(frames)} frames (1 Hz simulated = {len(frames) / 3600:.2f} h; log written in {prep_s:.0f} s), "
              f"{poses} poses in {elapsed:.0f} s = {figures['per_s']:.1f} frames/s, exit {node.returncode}")
        print(f"  RSS peak in the first tenth {figures['rss_first_tenth_mb']:.1f} MB, in the last tenth "
              f"{figures['rss_last_tenth_mb']:.1f} MB, overall {figures['rss_peak_mb']:.1f} MB")
        print(f"  {figures['summary']}")
    return figures


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--phase", choices=["burst", "long", "all"], default="all")
    parser.add_argument("--seconds", type=float, default=20.0, help="burst duration")
    parser.add_argument("--rate", type=float, default=100.0, help="burst frame rate (10x the demo's 10 Hz)")
    parser.add_argument("--oversized-every", type=int, default=10, help="every Nth burst message is oversized")
    parser.add_argument("--frames", type=int, default=3600, help="long run: frames at 1 Hz simulated time")
    parser.add_argument("--particles", type=int, default=20000)
    args = parser.parse_args(argv)
    ok = True
    if args.phase in ("burst", "all"):
        f = burst(args.seconds, args.rate, args.oversized_every, args.particles)
        ok &= f["alive"] and f["newest_answered"] and f["stale"] > 0
    if args.phase in ("long", "all"):
        f = long_run(args.frames, args.particles)
        ok &= f["exit_code"] == 0 and f["poses"] == f["frames"]
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
