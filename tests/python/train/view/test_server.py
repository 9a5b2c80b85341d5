"""train.view.server: the HTTP/SSE server and the command. The browser end:
tests/integration/test_live_view_screenshot.py."""
import json
import threading
import urllib.error
import urllib.request
from io import BytesIO

import numpy as np
import pytest
from PIL import Image

from train.core.geometry import GeoTransform
from train.view import flight, server as view_server
from train.view.flight import FlightView, TruthFile

from .fakes import ORIGIN, particles, pose


@pytest.fixture
def server():
    image = np.zeros((400, 200, 3), np.uint8)
    background = view_server.map_background(image, GeoTransform(*ORIGIN, 2.0), "EPSG:32618", "test", max_px=100)
    view = FlightView(ORIGIN, TruthFile(None, {}))
    stop = threading.Event()
    httpd = view_server.ViewServer(("127.0.0.1", 0), view_server.make_handler(view, background, stop))
    thread = threading.Thread(target=httpd.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
    thread.start()
    yield view, f"http://127.0.0.1:{httpd.server_address[1]}/"
    stop.set()
    httpd.shutdown()
    httpd.server_close()


def test_server_serves_page_map_config_state_and_events(server):
    view, url = server
    page = urllib.request.urlopen(url, timeout=10).read().decode()
    assert '<canvas id="canvas">' in page and "view.js" in page and "http" not in page.replace(url, "")
    assert b"EventSource" in urllib.request.urlopen(url + "view.js", timeout=10).read()
    map_image = Image.open(BytesIO(urllib.request.urlopen(url + "map.jpg", timeout=10).read()))
    assert map_image.size == (50, 100)  # 200×400 reduced to at most 100 px
    config = json.load(urllib.request.urlopen(url + "config.json", timeout=10))
    assert config == {"name": "test", "crs": "EPSG:32618", "x0": ORIGIN[0], "y0": ORIGIN[1], "width_m": 400.0,
                      "height_m": 800.0, "ellipse_sigmas": 2.0,
                      "track_max_points": flight.TRACK_MAX_POINTS}
    view.on_pose(pose(7, 583010.0, 4506990.0))
    assert json.load(urllib.request.urlopen(url + "state.json", timeout=10))["pose"]["utime"] == 7
    stream = urllib.request.urlopen(url + "events", timeout=10)
    assert stream.headers["Content-Type"] == "text/event-stream"
    assert stream.readline() == b"event: history\n"
    assert json.loads(stream.readline().removeprefix(b"data: "))["pose"]["e"] == 10.0
    assert stream.readline() == b"\n"
    view.on_particles(particles(7, [583001.0], [4506999.0]))
    assert stream.readline() == b"event: particles\n"
    assert json.loads(stream.readline().removeprefix(b"data: "))["e"] == [1.0]
    stream.close()
    with pytest.raises(urllib.error.HTTPError) as error:
        urllib.request.urlopen(url + "nothing", timeout=10)
    assert error.value.code == 404


@pytest.mark.parametrize("arguments, message", [
    (["--area", "demo", "--port", "70000"], "is not a TCP port"),
    (["--area", "demo", "--speed", "-1"], "--speed must be"),
    (["--area", "demo", "--log-in", "missing.lcmlog"], "no such file"),
    (["--area", "no/such/area"], "no/such/area"),
])
def test_bad_arguments_are_one_line_errors(arguments, message, capsys):
    assert view_server.main(arguments) == 1
    error = capsys.readouterr().err
    assert message in error and error.count("\n") == 1

