"""Cross-language and LCM tests: they run the C++ executables from build/ and talk over LCM.

LCM's UDP multicast needs a route; `make test` runs pytest inside scripts/in_netns.sh, a private
network namespace that has one. Run these tests the same way:
    scripts/in_netns.sh .venv/bin/python -m pytest tests/integration
"""
import errno
import os
import socket
import sys
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
# AERLOC_BUILD: another build directory (parallel work on one checkout); default build/.
BUILD = Path(os.environ.get("AERLOC_BUILD", REPO_ROOT / "build")).resolve()
sys.path.insert(0, str(REPO_ROOT / "python"))


def multicast_route() -> bool:
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        probe.connect(("239.255.76.67", 7667))
        return True
    except OSError as error:
        if error.errno == errno.ENETUNREACH:
            return False
        raise
    finally:
        probe.close()


@pytest.fixture
def executable():
    def find(name: str) -> Path:
        path = BUILD / name
        if not path.is_file():
            pytest.fail(f"{path} missing: build first (make build)")
        return path
    return find


@pytest.fixture
def lcm_network():
    """An LCM URL on which multicast works (fails, rather than skips, without a route)."""
    if not multicast_route():
        pytest.fail("no multicast route: run the tests under scripts/in_netns.sh (make test does)")
    return "udpm://239.255.76.67:7667?ttl=0"
