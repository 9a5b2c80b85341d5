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
(train/view/page/, a canvas and a few hundred lines of JavaScript, nothing fetched from outside)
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
import sys
import threading
from dataclasses import dataclass
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import numpy as np
from PIL import Image

from ..core.raster import read_map_raster
from ..sim.area import load_area
from .flight import ELLIPSE_SIGMAS, TRACK_MAX_POINTS, FlightView, TruthFile
from .sources import PROG, decode_handlers, lcm_listener, replay_log

PAGE_DIR = Path(__file__).resolve().parent / "page"
PAGE_FILES = {"/": ("index.html", "text/html; charset=utf-8"),
              "/view.js": ("view.js", "text/javascript; charset=utf-8"),
              "/view.css": ("view.css", "text/css; charset=utf-8")}
CHANNELS = {"pose": "AERLOC_POSE", "particles": "AERLOC_PARTICLES", "odometry": "AERLOC_ODOMETRY"}
KEEPALIVE_S = 10.0         # an SSE comment this often keeps proxies and the browser's connection open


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
        area = load_area(args.area)
        image, transform, crs, name = area.map, area.transform, area.crs, args.area.name
    else:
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
