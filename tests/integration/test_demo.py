"""The whole chain, as `make demo` runs it: simulator → LCM → aerloc_node → LCM → listener."""
import json
import subprocess
import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]
FINAL_ERROR_BOUND_M = 95.0  # the paper's convergence radius (§VI)


def test_demo_flight_is_localised(executable, lcm_network, tmp_path):
    executable("aerloc_node")
    result = subprocess.run([sys.executable, "-m", "train.demo", "--out", str(tmp_path), "--lcm-url", lcm_network,
                             # make demo's 10 Hz: at 20 Hz a loaded 2-core machine made the node drop
                             # stale frames (live mode keeps the newest), 197 poses of 200.
                             "--steps", "200", "--rate", "10"], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["poses_received"] == summary["steps"] == 200
    assert summary["final_error_m"] < FINAL_ERROR_BOUND_M, summary
    assert summary["converged_step"] is not None
    assert (tmp_path / "demo.png").stat().st_size > 10_000
