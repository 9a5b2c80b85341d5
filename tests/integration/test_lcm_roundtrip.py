"""Both messages survive Python → C++ → Python over LCM unchanged (same lcm-gen definitions)."""
import subprocess
import time

import lcm
import numpy as np
import pytest

from train.runtime.messages import aerloc


def sample_image():
    message = aerloc.image_t()
    message.utime = 1_700_000_000_123_456
    message.width, message.height = 5, 3
    message.encoding = aerloc.image_t.ENCODING_BGR8
    message.metres_per_pixel = 0.875
    message.data = bytes(np.random.default_rng(0).integers(0, 256, 45, dtype=np.uint8))
    message.size = len(message.data)
    return message


def sample_pose():
    message = aerloc.pose_t()
    message.utime = -42
    message.latitude, message.longitude = 40.712345678, -74.006543210
    message.yaw = -3.0
    message.x, message.y = 583123.25, 4506999.5
    message.covariance = [[1.5, 0.25, 0.0], [0.25, 2.5, -0.125], [0.0, -0.125, 0.01]]
    message.effective_particles = 1234.5
    message.particles = 5000
    message.converged = True
    return message


def as_lists(value):
    return [as_lists(v) for v in value] if isinstance(value, (list, tuple)) else value


def fields(message):
    """All fields; decoded arrays come back as tuples, so compare them as lists."""
    return {name: as_lists(getattr(message, name)) for name in message.__slots__}


@pytest.mark.parametrize("make, message_type", [(sample_image, aerloc.image_t), (sample_pose, aerloc.pose_t)])
def test_round_trip_through_cpp(executable, lcm_network, make, message_type):
    kind = message_type.__name__
    echo = subprocess.Popen([str(executable("aerloc_lcm_echo")), "--lcm-url", lcm_network, "--count", "1000",
                             "--timeout", "20", "IN_IMAGE:OUT_IMAGE", "IN_POSE:OUT_POSE"],
                            stderr=subprocess.PIPE, text=True)
    connection = lcm.LCM(lcm_network)
    received = []
    connection.subscribe("OUT_" + kind.split("_")[0].upper(), lambda _, data: received.append(message_type.decode(data)))
    sent = make()
    try:
        deadline = time.monotonic() + 15
        # The echo process subscribes at its own pace: publish until the first copy comes back.
        while not received and time.monotonic() < deadline:
            connection.publish("IN_" + kind.split("_")[0].upper(), sent.encode())
            connection.handle_timeout(100)
    finally:
        echo.terminate()
        echo.wait(5)
    assert received, f"no {kind} came back from aerloc_lcm_echo"
    assert fields(received[0]) == fields(sent)
