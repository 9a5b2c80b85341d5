"""The flight as the live view knows it (train.view, issue 17): the estimate, its 2σ ellipse,
the particle cloud, the odometry and truth tracks, as pure functions of the node's messages, and
the events the page draws. Tested without sockets."""
from __future__ import annotations

import math
import queue
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..sim.simulate import read_truth

ELLIPSE_SIGMAS = 2.0       # the ellipse drawn around the estimate: 2σ of its x/y covariance
TRACK_STEP_M = 1.0         # a track point is kept when it is this far from the previous one
TRACK_MAX_POINTS = 20_000  # per track; beyond it every other point is dropped (hours of flight)
CLIENT_QUEUE = 256         # events waiting for one browser; a browser that falls this far behind
                           # is disconnected, and its EventSource reconnects and gets the history


def ellipse(covariance, sigmas: float = ELLIPSE_SIGMAS) -> list[float] | None:
    """Semi-axes (major, minor, metres) and the major axis' angle (radians, counter-clockwise from
    east) of the ``sigmas``-σ ellipse of a pose's x/y covariance; None when it is not a finite
    positive semi-definite matrix."""
    block = np.asarray(covariance, dtype=float)[:2, :2]
    if not np.all(np.isfinite(block)):
        return None
    values, vectors = np.linalg.eigh((block + block.T) / 2)
    if values[0] < -1e-9 * max(1.0, abs(values[1])):
        return None
    values = np.clip(values, 0.0, None)
    major = vectors[:, 1]
    return [sigmas * math.sqrt(values[1]), sigmas * math.sqrt(values[0]), math.atan2(major[1], major[0])]


def finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


class Track:
    """A decimated polyline of [e, n, *flags]: a point closer than TRACK_STEP_M to the previous
    one, with the same flags, is skipped."""

    def __init__(self):
        self.points: list[list] = []

    def add(self, e: float, n: float, *flags) -> list | None:
        """The point as kept, or None when it was skipped."""
        if self.points:
            last = self.points[-1]
            if math.hypot(e - last[0], n - last[1]) < TRACK_STEP_M and list(flags) == last[2:]:
                return None
        point = [round(e, 1), round(n, 1), *flags]
        self.points.append(point)
        if len(self.points) > TRACK_MAX_POINTS:
            self.points = self.points[::2]
        return point


@dataclass
class TruthFile:
    """A flight's ground truth (train.simulate's CSV: utime, x, y, yaw, …), re-read whenever the
    file changes: the demo writes it once its flight is drawn, after the view has started."""
    path: Path | None
    poses: dict[int, tuple[float, float, float]]
    first_utime: int | None = None
    _stamp: tuple[int, int] | None = None

    def refresh(self) -> bool:
        """Re-read when the file appeared or changed; True when it did."""
        if self.path is None:
            return False
        try:
            status = self.path.stat()
        except FileNotFoundError:
            return False
        stamp = (status.st_mtime_ns, status.st_size)
        if stamp == self._stamp:
            return False

        truth = read_truth(self.path)
        self._stamp = stamp
        self.poses = {int(u): (float(x), float(y), float(a))
                      for u, x, y, a in zip(truth["utime"], truth["x"], truth["y"], truth["yaw"])}
        self.first_utime = int(truth["utime"][0]) if len(truth["utime"]) else None
        return True


class FlightView:
    """The state the page draws, updated by the node's messages; each update becomes an event
    for every connected browser (``subscribe``)."""

    def __init__(self, origin: tuple[float, float], truth: TruthFile):
        self.x0, self.y0 = origin
        self.truth = truth
        self.lock = threading.Lock()
        self.clients: list[queue.Queue] = []
        self.pose: dict | None = None
        self.particles: dict | None = None
        self.tracks = {"estimate": Track(), "odometry": Track(), "truth": Track()}
        self.dead_reckoning: list[float] | None = None  # x, y, yaw of the odometry track's head
        self.dead_reckoning_utime: int | None = None    # odometry up to this image is integrated
        self.messages = 0

    def local(self, x: float, y: float) -> tuple[float, float]:
        """Map frame → metres east and north of the map's north-west corner (what the page draws)."""
        return x - self.x0, y - self.y0

    # Messages in ------------------------------------------------------------------------------
    def count(self) -> None:
        """One more message received on the view's channels, used or not (what a test replaying
        a log in lockstep waits for: /state.json's "messages")."""
        with self.lock:
            self.messages += 1

    def on_pose(self, message) -> None:
        self.count()
        if not finite(message.x, message.y, message.yaw):
            return
        self.truth.refresh()
        e, n = self.local(message.x, message.y)
        pose = {"utime": message.utime, "e": round(e, 1), "n": round(n, 1), "yaw": round(message.yaw, 4),
                "ellipse": None, "converged": bool(message.converged),
                "cluster_weight": round(message.cluster_weight, 3) if finite(message.cluster_weight) else None,
                "effective_particles": round(message.effective_particles, 1)
                if finite(message.effective_particles) else None,
                "particles": int(message.particles), "truth": None, "error_m": None, "track": None}
        axes = ellipse(message.covariance)
        if axes is not None:
            pose["ellipse"] = [round(axes[0], 2), round(axes[1], 2), round(axes[2], 4)]
        truth = self.truth.poses.get(message.utime)
        events = []
        with self.lock:
            if truth is not None:
                te, tn = self.local(truth[0], truth[1])
                pose["truth"] = {"e": round(te, 1), "n": round(tn, 1), "yaw": round(truth[2], 4),
                                 "track": self.tracks["truth"].add(te, tn) is not None}
                pose["error_m"] = round(math.hypot(message.x - truth[0], message.y - truth[1]), 1)
            # The page appends "track" (the point the estimate's track kept, or null) as the server did.
            pose["track"] = self.tracks["estimate"].add(e, n, int(pose["converged"]))
            self.pose = pose
            events.append(("pose", pose))
            start = self._odometry_start(message)
            if start is not None:
                events.append(("odometry", start))
            self._publish(events)

    def _odometry_start(self, pose) -> dict | None:
        """Anchor the odometry track: the true initial pose when known, else this pose once the
        node flags it converged."""
        if self.dead_reckoning is not None:
            return None
        first = self.truth.first_utime
        if first is not None and first in self.truth.poses and pose.utime >= first:
            self.dead_reckoning, self.dead_reckoning_utime = list(self.truth.poses[first]), first
        elif first is None and pose.converged:
            self.dead_reckoning, self.dead_reckoning_utime = [pose.x, pose.y, pose.yaw], pose.utime
        else:
            return None
        e, n = self.local(*self.dead_reckoning[:2])
        self.tracks["odometry"].add(e, n)
        return {"utime": self.dead_reckoning_utime, "e": round(e, 1), "n": round(n, 1)}

    def on_odometry(self, message) -> None:
        """Integrate the node's odometry (forward/left/dyaw in the previous body frame, as
        train.metrics.dead_reckoning) from the anchor on; a failed step adds no motion."""
        self.count()
        with self.lock:
            if self.dead_reckoning is None or message.utime <= self.dead_reckoning_utime:
                return
            self.dead_reckoning_utime = message.utime
            if not (message.valid and finite(message.forward, message.left, message.dyaw)):
                return
            x, y, yaw = self.dead_reckoning
            x += math.cos(yaw) * message.forward - math.sin(yaw) * message.left
            y += math.sin(yaw) * message.forward + math.cos(yaw) * message.left
            yaw = math.atan2(math.sin(yaw + message.dyaw), math.cos(yaw + message.dyaw))
            self.dead_reckoning = [x, y, yaw]
            e, n = self.local(x, y)
            if self.tracks["odometry"].add(e, n) is not None:
                self._publish([("odometry", {"utime": message.utime, "e": round(e, 1), "n": round(n, 1)})])

    def on_particles(self, message) -> None:
        self.count()
        x = np.asarray(message.x, dtype=float)
        y = np.asarray(message.y, dtype=float)
        if message.count != len(x) or len(x) != len(y):
            return
        keep = np.isfinite(x) & np.isfinite(y)
        cloud = {"utime": message.utime, "total": int(message.total),
                 "e": np.round(x[keep] - self.x0, 1).tolist(), "n": np.round(y[keep] - self.y0, 1).tolist()}
        with self.lock:
            self.particles = cloud
            self._publish([("particles", cloud)])

    # Events out -------------------------------------------------------------------------------
    def history(self) -> dict:
        with self.lock:
            return self._history()

    def _history(self) -> dict:
        return {"pose": self.pose, "particles": self.particles, "messages": self.messages,
                "tracks": {name: list(track.points) for name, track in self.tracks.items()}}

    def subscribe(self) -> queue.Queue:
        """A queue of (event, data) for one browser, starting with the history."""
        events: queue.Queue = queue.Queue(CLIENT_QUEUE)
        with self.lock:
            events.put(("history", self._history()))
            self.clients.append(events)
        return events

    def unsubscribe(self, events: queue.Queue) -> None:
        with self.lock:
            if events in self.clients:
                self.clients.remove(events)

    def _publish(self, events: list[tuple[str, dict]]) -> None:
        """Under the lock: hand ``events`` to every browser; a full queue gets a None, which
        ends that browser's stream (it reconnects and starts again from the history)."""
        for client in list(self.clients):
            try:
                for event in events:
                    client.put_nowait(event)
            except queue.Full:
                self.clients.remove(client)
                with client.mutex:
                    client.queue.clear()
                client.put_nowait(None)
