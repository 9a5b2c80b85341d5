"""aerloc_view: the live view (issue 17). The map, the particle cloud, the estimate with its 2σ
ellipse, the odometry track and, when known, the ground truth, in a web browser, updated as the
node's messages arrive.

    python -m train.live_view --area demo                        # live, over LCM; open http://HOST:8765/
    python -m train.live_view --map city_map.tif --port 8080     # any georeferenced map raster
    python -m train.live_view --area demo --log-in poses.lcmlog  # replay a recorded flight
    lcm-logger -f /dev/stdout | python -m train.live_view --area demo --log-in -   # a logger's stream

Why a web page served from the companion computer: the computer on the aircraft is headless, and
the people watching sit at a ground station, a laptop or a tablet with a browser. This process
(standard library HTTP and Server-Sent Events, no new dependency) runs beside the node; the page
(live_view_page/, a canvas and a few hundred lines of JavaScript, nothing fetched from outside)
opens in any browser that reaches the computer. docs/live_view.md says more.

Messages in: aerloc.pose_t (the estimate; its x/y covariance gives the 2σ ellipse),
aerloc.particles_t (the node's opt-in downsampled cloud, `--particles-channel`),
aerloc.odometry_t (integrated into the odometry track). Ground truth comes from a flight's truth
CSV (train.simulate --truth, the demo's out/demo/truth.csv), re-read when it changes; the
odometry track starts at the true initial pose when the truth is known (as the demo's plot),
else at the first pose the node flags converged.

Events out (GET /events, text/event-stream): ``history`` (everything so far, on connecting),
``pose``, ``particles`` and ``odometry``; positions are metres east and north of the map's
north-west corner, rounded to 0.1 m. GET /state.json is the history as one JSON document.
"""
from __future__ import annotations

import argparse
import functools
import io
import json
import math
import queue
import struct
import sys
import threading
import time
from dataclasses import dataclass
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import BinaryIO, Callable, Iterator

import numpy as np
from PIL import Image

PROG = "aerloc_view"
PAGE_DIR = Path(__file__).resolve().parent / "live_view_page"
PAGE_FILES = {"/": ("index.html", "text/html; charset=utf-8"),
              "/view.js": ("view.js", "text/javascript; charset=utf-8"),
              "/view.css": ("view.css", "text/css; charset=utf-8")}
CHANNELS = {"pose": "AERLOC_POSE", "particles": "AERLOC_PARTICLES", "odometry": "AERLOC_ODOMETRY"}
ELLIPSE_SIGMAS = 2.0       # the ellipse drawn around the estimate: 2σ of its x/y covariance
TRACK_STEP_M = 1.0         # a track point is kept when it is this far from the previous one
TRACK_MAX_POINTS = 20_000  # per track; beyond it every other point is dropped (hours of flight)
CLIENT_QUEUE = 256         # events waiting for one browser; a browser that falls this far behind
                           # is disconnected, and its EventSource reconnects and gets the history
KEEPALIVE_S = 10.0         # an SSE comment this often keeps proxies and the browser's connection open
LOG_SYNC = 0xEDA1DA01      # LCM log event marker (lcm/eventlog.c)
_LOG_HEADER = struct.Struct(">IqqII")  # sync, event number, timestamp µs, channel length, data length


# ---------------------------------------------------------------------------------------------
# The flight as the view knows it: pure functions of the messages, tested without sockets.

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
        from .simulate import read_truth  # torch comes with train.simulate: only when truth is asked for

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


# ---------------------------------------------------------------------------------------------
# Message sources: LCM live, or an LCM log (a file, or a logger's stream on stdin).

def decode_handlers(view: FlightView, channels: dict[str, str]) -> dict[str, Callable[[bytes], None]]:
    from .messages import aerloc

    types = {"pose": (aerloc.pose_t, view.on_pose), "particles": (aerloc.particles_t, view.on_particles),
             "odometry": (aerloc.odometry_t, view.on_odometry)}
    handlers = {}
    for kind, channel in channels.items():
        message_type, handle = types[kind]
        handlers[channel] = lambda data, message_type=message_type, handle=handle: handle(message_type.decode(data))
    return handlers


def dispatch(handlers: dict[str, Callable[[bytes], None]], channel: str, data: bytes) -> None:
    """One message to its handler; one that does not decode is reported and skipped."""
    handler = handlers.get(channel)
    if handler is None:
        return
    try:
        handler(data)
    except (ValueError, struct.error, IndexError) as error:
        print(f"{PROG}: skipped a message on {channel} that does not decode ({error})", file=sys.stderr)


def log_events(stream: BinaryIO) -> Iterator[tuple[int, str, bytes]]:
    """(timestamp µs, channel, data) of every event of an LCM log (lcm-logger's format), read as
    it arrives: a pipe from `lcm-logger -f /dev/stdout` works as well as a file. ValueError on a
    stream that is not an LCM log; a truncated last event (a logger still writing) ends it."""
    while True:
        header = stream.read(_LOG_HEADER.size)
        if len(header) < _LOG_HEADER.size:
            return
        sync, _, timestamp, channel_length, data_length = _LOG_HEADER.unpack(header)
        if sync != LOG_SYNC:
            raise ValueError("not an LCM log (bad event marker)")
        if channel_length > 1 << 16 or data_length > 1 << 30:
            raise ValueError(f"LCM log event of {channel_length} + {data_length} bytes: corrupt")
        channel = stream.read(channel_length)
        data = stream.read(data_length)
        if len(channel) < channel_length or len(data) < data_length:
            return
        yield timestamp, channel.decode("utf-8", "replace"), data


def replay_log(stream: BinaryIO, handlers, speed: float, stop: threading.Event) -> None:
    """Hand a log's events to ``handlers`` at ``speed`` times the pace of their timestamps (0: as
    fast as they are read). A live stream arrives at its own pace, so it is never delayed. The
    page keeps showing the end of the flight once the log is over."""
    start_wall = start_stamp = None
    try:
        for timestamp, channel, data in log_events(stream):
            if stop.is_set():
                return
            if speed > 0:
                if start_wall is None:
                    start_wall, start_stamp = time.monotonic(), timestamp
                wait = start_wall + (timestamp - start_stamp) / 1e6 / speed - time.monotonic()
                if wait > 0 and stop.wait(wait):
                    return
            dispatch(handlers, channel, data)
    except (OSError, ValueError) as error:
        print(f"{PROG}: --log-in: {error}", file=sys.stderr, flush=True)
        return
    print(f"{PROG}: end of the log; still serving its last state", file=sys.stderr, flush=True)


def lcm_listener(lcm_url: str, handlers) -> Callable[[threading.Event], None]:
    """Subscribes now (so that a bad URL is reported before serving); the returned loop handles
    messages until ``stop``."""
    import lcm

    connection = lcm.LCM(lcm_url) if lcm_url else lcm.LCM()
    for channel in handlers:
        connection.subscribe(channel, lambda name, data: dispatch(handlers, name, data))

    def loop(stop: threading.Event) -> None:
        while not stop.is_set():
            connection.handle_timeout(100)

    return loop


# ---------------------------------------------------------------------------------------------
# The map and the HTTP server.

@dataclass
class MapBackground:
    jpeg: bytes
    config: dict  # served as /config.json: name, CRS, north-west corner (x0, y0) and size in metres


def map_background(image: np.ndarray, transform, crs: str, name: str, max_px: int) -> MapBackground:
    """The map raster as a JPEG of at most ``max_px`` on its long side (a browser's canvas and a
    radio link both like it small), and what the page needs to place things on it."""
    height, width = image.shape[:2]
    picture = Image.fromarray(image)
    factor = max(1, math.ceil(max(height, width) / max_px))
    if factor > 1:
        picture = picture.reduce(factor)
    buffer = io.BytesIO()
    picture.save(buffer, format="JPEG", quality=85)
    return MapBackground(buffer.getvalue(), {"name": name, "crs": crs, "x0": transform.x0, "y0": transform.y0,
                                             "width_m": width * transform.gsd, "height_m": height * transform.gsd,
                                             "ellipse_sigmas": ELLIPSE_SIGMAS, "track_max_points": TRACK_MAX_POINTS})


def load_background(args) -> tuple[MapBackground, tuple[float, float]]:
    """The map of --area (train.area's area.yaml) or --map (a GeoTIFF / world-file raster), and
    its north-west corner in the map frame."""
    if args.area is not None:
        from .area import load_area

        area = load_area(args.area)
        image, transform, crs, name = area.map, area.transform, area.crs, args.area.name
    else:
        from .raster import read_map_raster

        raster = read_map_raster(args.map, args.crs)
        image, transform, crs, name = raster.image, raster.transform, raster.crs, args.map.name
    return map_background(image, transform, crs, name, args.map_px), (transform.x0, transform.y0)


def make_handler(view: FlightView, background: MapBackground, stop: threading.Event):
    class Handler(BaseHTTPRequestHandler):
        server_version = PROG

        def log_message(self, format, *args):  # noqa: A002 (the base class' name)
            pass  # one line per request would drown the terminal; errors still reach the page

        def do_GET(self):  # noqa: N802 (http.server's name)
            path = self.path.split("?", 1)[0]
            if path in PAGE_FILES:
                name, content_type = PAGE_FILES[path]
                self.reply((PAGE_DIR / name).read_bytes(), content_type)
            elif path == "/map.jpg":
                self.reply(background.jpeg, "image/jpeg", cache=True)
            elif path == "/config.json":
                self.reply(json.dumps(background.config).encode(), "application/json")
            elif path == "/state.json":
                self.reply(json.dumps(view.history(), allow_nan=False).encode(), "application/json")
            elif path == "/events":
                self.stream()
            else:
                self.send_error(HTTPStatus.NOT_FOUND, f"no {path} here")

        def reply(self, body: bytes, content_type: str, cache: bool = False) -> None:
            self.send_response(HTTPStatus.OK)
            self.send_header("Content-Type", content_type)
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "max-age=3600" if cache else "no-store")
            self.end_headers()
            self.wfile.write(body)

        def stream(self) -> None:
            self.send_response(HTTPStatus.OK)
            self.send_header("Content-Type", "text/event-stream")
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            events = view.subscribe()
            try:
                while not stop.is_set():
                    try:
                        event = events.get(timeout=KEEPALIVE_S)
                    except queue.Empty:
                        self.wfile.write(b": keepalive\n\n")
                        self.wfile.flush()
                        continue
                    if event is None:
                        return
                    name, data = event
                    self.wfile.write(f"event: {name}\ndata: {json.dumps(data, allow_nan=False)}\n\n".encode())
                    self.wfile.flush()
            except (BrokenPipeError, ConnectionResetError):
                return
            finally:
                view.unsubscribe(events)

    return Handler


class ViewServer(ThreadingHTTPServer):
    daemon_threads = True  # an open event stream must not keep the process alive at exit


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument("--area", type=Path, help="an area directory (area.yaml + map.jpg, train.area)")
    where.add_argument("--map", type=Path, help="a georeferenced map raster (GeoTIFF, or an image with a world file)")
    parser.add_argument("--crs", default=None, help="with --map: the raster's CRS when the file does not record it")
    parser.add_argument("--truth", type=Path, default=None,
                        help="a flight's ground-truth CSV (train.simulate --truth); read when it appears")
    parser.add_argument("--host", default="0.0.0.0", help="address to serve on (default: every interface)")
    parser.add_argument("--port", type=int, default=8765, help="TCP port (0: any free one; default 8765)")
    parser.add_argument("--lcm-url", default="", help="LCM provider (default: LCM's default udpm)")
    parser.add_argument("--log-in", default=None,
                        help="read the messages from this LCM log instead of LCM ('-': standard input)")
    parser.add_argument("--speed", type=float, default=1.0,
                        help="with --log-in: replay at this many times the log's pace (0: at once)")
    parser.add_argument("--map-px", type=int, default=4096, help="long side of the map image sent to browsers")
    for kind, channel in CHANNELS.items():
        parser.add_argument(f"--{kind}-channel", default=channel, help=f"aerloc.{kind}_t in (default {channel})")
    args = parser.parse_args(argv)
    try:
        if not 0 <= args.port <= 65535:
            raise ValueError(f"--port {args.port} is not a TCP port")
        if not (args.speed >= 0 and math.isfinite(args.speed)):
            raise ValueError(f"--speed must be a finite number ≥ 0, not {args.speed}")
        if args.map_px < 64:
            raise ValueError(f"--map-px must be at least 64, not {args.map_px}")
        if args.log_in not in (None, "-") and not Path(args.log_in).is_file():
            raise FileNotFoundError(f"--log-in {args.log_in}: no such file")
        background, origin = load_background(args)
        truth = TruthFile(args.truth, {})
        truth.refresh()
        view = FlightView(origin, truth)
        handlers = decode_handlers(view, {kind: getattr(args, f"{kind}_channel") for kind in CHANNELS})
        stop = threading.Event()
        if args.log_in is None:
            source = lcm_listener(args.lcm_url, handlers)
        else:
            stream = sys.stdin.buffer if args.log_in == "-" else open(args.log_in, "rb")
            source = functools.partial(replay_log, stream, handlers, args.speed)
        server = ViewServer((args.host, args.port), make_handler(view, background, stop))
    except (OSError, ValueError, KeyError, RuntimeError, ImportError) as error:
        print(f"{PROG}: {error}", file=sys.stderr)
        return 1
    threading.Thread(target=source, args=(stop,), daemon=True).start()
    host, port = server.server_address[:2]
    shown = "localhost" if host in ("0.0.0.0", "127.0.0.1") else host
    print(f"{PROG}: serving {background.config['name']} on http://{shown}:{port}/ (Ctrl-C to stop)",
          file=sys.stderr, flush=True)
    try:
        server.serve_forever(poll_interval=0.2)
    finally:
        stop.set()
        server.server_close()
    return 0


if __name__ == "__main__":
    from .interrupt import run_main

    run_main(main, PROG)
