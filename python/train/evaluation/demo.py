"""The end-to-end demo: a simulated flight over the demo area, localised by aerloc_node.

    python -m train.demo --out out/demo        (make demo runs it in a network namespace)

Three processes talk over LCM as they would on an aircraft: the simulator publishes camera
images, aerloc_node publishes a pose (and its odometry and status) for each, and this process
listens. At the end it prints a summary and plots ground truth, visual odometry alone and the
filter's estimate over the map.
"""
from __future__ import annotations

import argparse
import json
import shlex
import subprocess
import sys
import threading
import time
from pathlib import Path

import lcm
import numpy as np

from ..core.atomic import atomic_path, write_text
from ..core.config import REPO_ROOT
from ..runtime.node import start_node
from ..sim.area import load_area
from ..sim.simulate import read_truth
from .metrics import CONVERGED_M, summarise


class Listener:
    """Collects the node's messages, keyed by image utime, on a background thread."""

    def __init__(self, lcm_url: str, channels: dict[str, str]):
        # Imported here: the generated LCM code exists only after a build (train.runtime.messages).
        from ..runtime.messages import aerloc

        self.connection = lcm.LCM(lcm_url) if lcm_url else lcm.LCM()
        self.messages: dict[str, dict[int, object]] = {kind: {} for kind in channels}
        types = {"pose": aerloc.pose_t, "odometry": aerloc.odometry_t, "status": aerloc.status_t}
        for kind, channel in channels.items():
            self.connection.subscribe(channel, lambda _, data, kind=kind: self._store(kind, types[kind], data))
        self._running = True
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._thread.start()

    def _store(self, kind, message_type, data):
        message = message_type.decode(data)
        self.messages[kind][message.utime] = message

    def _loop(self):
        while self._running:
            self.connection.handle_timeout(50)

    def stop(self):
        self._running = False
        self._thread.join()


def plot(area, truth, estimate, vo, summary, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, (ax_map, ax_error) = plt.subplots(1, 2, figsize=(13, 6), gridspec_kw={"width_ratios": [1.1, 1]})
    width_m, height_m = area.size_m
    t = area.transform
    ax_map.imshow(area.map[::4, ::4], extent=(0, width_m, -height_m, 0))
    ax_map.imshow(area.aerial[::4, ::4], extent=(0, width_m, -height_m, 0), alpha=0.35)
    for track, style, label in ((np.stack([truth["x"], truth["y"]], 1), "k-", "ground truth"),
                                (vo, "b--", "visual odometry alone (from the true start)"),
                                (estimate, "r-", "aerloc (filter)")):
        ax_map.plot(track[:, 0] - t.x0, track[:, 1] - t.y0, style, lw=1.6, label=label)
    ax_map.plot(truth["x"][0] - t.x0, truth["y"][0] - t.y0, "ko", ms=6)
    ax_map.set(xlabel="east (m)", ylabel="north (m)", title="demo flight over the map")
    ax_map.legend(loc="lower right", fontsize=8)
    steps = np.arange(len(truth["x"]))
    ax_error.plot(steps, np.hypot(estimate[:, 0] - truth["x"], estimate[:, 1] - truth["y"]), "r-", label="aerloc")
    ax_error.plot(steps, np.hypot(vo[:, 0] - truth["x"], vo[:, 1] - truth["y"]), "b--", label="odometry alone")
    ax_error.axhline(CONVERGED_M, color="grey", ls=":", label=f"{CONVERGED_M:g} m")
    ax_error.set(xlabel="step (1 s)", ylabel="position error (m)", yscale="log",
                 title=f"final error {summary['final_error_m']:.1f} m")
    ax_error.legend(fontsize=8)
    figure.tight_layout()
    with atomic_path(path) as tmp:
        figure.savefig(tmp, dpi=110)


def run_demo(args) -> dict:
    node = Path(args.node)
    for required in (node, args.grid, args.model):
        if not Path(required).exists():
            raise FileNotFoundError(f"missing {required} (run make build)")
    args.out.mkdir(parents=True, exist_ok=True)
    channels = {"pose": "AERLOC_POSE", "odometry": "AERLOC_ODOMETRY", "status": "AERLOC_STATUS"}
    listener = Listener(args.lcm_url, channels)
    node_command = [str(node), "--grid", str(args.grid), "--model", str(args.model), "--seed", str(args.seed),
                    "--max-images", str(args.steps)]
    if args.lcm_url:
        node_command += ["--lcm-url", args.lcm_url]
    node_command += shlex.split(args.node_args)
    node_process, node_log = start_node(node_command, timeout_s=30)
    truth_path = args.out / "truth.csv"
    publisher = [sys.executable, "-m", "train.simulate", "--area", str(args.area), "--steps", str(args.steps),
                 "--seed", str(args.seed), "--rate", str(args.rate), "--truth", str(truth_path)]
    if args.lcm_url:
        publisher += ["--lcm-url", args.lcm_url]
    subprocess.run(publisher, check=True)
    try:
        node_process.wait(timeout=30)
    except subprocess.TimeoutExpired:
        node_process.terminate()
        node_process.wait(timeout=10)
    time.sleep(0.3)  # the last messages are in flight
    listener.stop()
    truth = read_truth(truth_path)
    statuses = listener.messages["status"]
    status = statuses[max(statuses)] if statuses else None
    summary, estimate, vo = summarise(truth, listener.messages["pose"], listener.messages["odometry"], status)
    summary["node_log"] = node_log[-1].rstrip() if node_log else ""
    write_text(args.out / "summary.json", json.dumps(summary, indent=2))
    plot(load_area(args.area), truth, estimate, vo, summary, args.out / "demo.png")
    return summary


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--area", type=Path, default=REPO_ROOT / "demo")
    parser.add_argument("--grid", type=Path, default=REPO_ROOT / "demo" / "grid.bin")
    parser.add_argument("--model", type=Path, default=REPO_ROOT / "models" / "image.onnx")
    parser.add_argument("--node", type=Path, default=REPO_ROOT / "build" / "aerloc_node")
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rate", type=float, default=10.0, help="images per second")
    parser.add_argument("--lcm-url", default="")
    parser.add_argument("--node-args", default="", help="extra aerloc_node options, e.g. '--particles 5000'")
    parser.add_argument("--out", type=Path, default=Path("out/demo"))
    args = parser.parse_args(argv)
    args.area, args.grid, args.model, args.node, args.out = (p.resolve() for p in (args.area, args.grid, args.model, args.node, args.out))
    try:
        summary = run_demo(args)
    except (OSError, RuntimeError, subprocess.CalledProcessError) as error:
        print(f"train.demo: {error}", file=sys.stderr)
        return 1
    converged = summary["converged_step"]
    print(f"demo: {summary['poses_received']}/{summary['steps']} poses over {summary['distance_flown_m']:.0f} m flown")
    print(f"  final error            {summary['final_error_m']:.1f} m, yaw {summary['final_yaw_error_deg']:.1f}°"
          f" (odometry alone: {summary['vo_only_final_error_m']:.1f} m)")
    print(f"  error below {CONVERGED_M:g} m from step {converged if converged is not None else 'never'}")
    if summary["mean_step_ms"] is not None:
        print(f"  mean time per step     {summary['mean_step_ms']:.1f} ms ({summary['odometry_failures']} odometry failures)")
    print(f"  plot                   {args.out / 'demo.png'}")
    return 0
