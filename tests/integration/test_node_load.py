"""aerloc_node under overload (issue 8): newest frame processed, stale ones and oversized messages
counted, memory bounded. The full figures come from bench/load_test.py (docs/reliability.md);
this is its short version (~10 s)."""
import importlib.util
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]


def load_test_module():
    spec = importlib.util.spec_from_file_location("load_test", REPO_ROOT / "bench" / "load_test.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_overload_drops_stale_frames_answers_the_newest_and_stays_flat(executable, lcm_network):
    load_test = load_test_module()
    # 200 Hz of frames (20x the demo's rate) at 20000 particles: far more than one core handles.
    # Every 10th message is oversized (a 2100x2100 frame above the node's 2048^2 limit, or a
    # 40-byte message whose size field claims 2 GB).
    f = load_test.burst(seconds=6.0, rate_hz=200.0, oversized_every=10, particles=20000, verbose=True)
    assert f["alive"] and f["exit_code"] == 0, "".join(f["log"])
    assert f["newest_answered"], "the last frame sent got no pose"
    assert f["stale"] > 0, "overloaded but nothing counted as stale"
    # Every message is accounted for: processed, stale or dropped (UDP may lose a few of the
    # 4 MB frames on the way: never more than were sent).
    assert f["received"] == f["processed"] + f["stale"] + f["dropped"]
    assert 0 < f["dropped"] <= f["sent_bad"]
    assert f["processed"] == f["poses"]
    # Bounded: a queue that grows would show as RSS growth and as latency growing with time.
    assert f["rss_peak_mb"] - f["rss_start_mb"] < 150.0, f
    assert f["latency_p50_ms"] < 500.0, f
