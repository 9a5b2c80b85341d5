"""The whole chain, as `make demo` runs it: simulator → LCM → aerloc_node → LCM → listener."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
FINAL_ERROR_BOUND_M = 95.0  # the paper's convergence radius (§VI)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_demo_flight_is_localised(executable, lcm_network, tmp_path, seed):
    executable("aerloc_node")
    # --process-all: the live node processes every frame instead of only the newest, so a loaded
    # machine delays poses but drops none (make demo keeps the newest-frame policy of a real
    # camera). Three seeds, three flights: every demo seed of 0-11 ends within 23 m.
    result = subprocess.run([sys.executable, "-m", "train.demo", "--out", str(tmp_path), "--lcm-url", lcm_network,
                             "--steps", "200", "--rate", "10", "--seed", str(seed), "--node-args=--process-all"],
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["poses_received"] == summary["steps"] == 200
    assert summary["final_error_m"] < FINAL_ERROR_BOUND_M, summary
    assert summary["converged_step"] is not None
    assert (tmp_path / "demo.png").stat().st_size > 10_000
