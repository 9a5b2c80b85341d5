"""The evaluation harness end to end: simulated flights → LCM logs → aerloc_node offline → metrics,
table and figures (python -m train.evaluate flights, docs/evaluation.md)."""
import json
import subprocess
import sys
from pathlib import Path

import lcm
import numpy as np
import yaml

from train.evaluation.flights import worker
from train.evaluation.flights.config import load_eval_config
from train.evaluation.flights.plan import prepare

REPO_ROOT = Path(__file__).resolve().parents[2]


def evaluate(config_path, out, *extra):
    return subprocess.run([sys.executable, "-m", "train.evaluate", "flights", "--config", str(config_path),
                           "--out", str(out), "--no-progress", *extra], capture_output=True, text=True, timeout=600)


def test_short_flights_through_the_real_node(executable, tmp_path):
    executable("aerloc_node")
    config = {"name": "smoke", "seed": 1, "cache": str(tmp_path / "cache"), "workers": 2, "length_km": [0.25, 0.35],
              "node_args": ["--particles", "4000", "--min-particles", "2000"], "embedding_every": 5,
              "areas": [{"dir": "demo", "grid": "demo/grid.bin", "trajectories": 2, "variants": {"blur": 1}}]}
    (tmp_path / "eval.yaml").write_text(yaml.safe_dump(config))
    result = evaluate(tmp_path / "eval.yaml", tmp_path / "out")
    assert result.returncode == 0, result.stderr
    out = tmp_path / "out"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["planned"] == summary["done"] == 3
    assert [(row["variant"], row["trajectories"], row["failed_runs"]) for row in summary["rows"]] == [
        ("none", 2, 0), ("none (first 1)", 1, 0), ("blur", 1, 0)]  # the variant beside the same flights unchanged
    locked_base = []
    for name in ("demo__none__000", "demo__none__001", "demo__blur__000"):
        trajectory = json.loads((out / "trajectories" / f"{name}.json").read_text())
        assert "error" not in trajectory, trajectory
        assert trajectory["poses_received"] == trajectory["steps"] > 40
        assert 250 <= trajectory["distance_flown_m"] <= 360
        tracks = np.load(out / "trajectories" / f"{name}.npz")
        errors = np.hypot(*(tracks["estimate"][:, :2] - tracks["truth"][:, :2]).T)
        assert trajectory["final_error_m"] == np.float64(errors[-1]).item()
        below = np.flatnonzero(errors < 95)
        assert trajectory["converged_step"] == (int(below[0]) if len(below) else None)
        # Locked (issue 14): below 95 m from some step to the end, that step recomputed here.
        above = np.flatnonzero(errors >= 95)
        lock = None if errors[-1] >= 95 else (int(above[-1]) + 1 if len(above) else 0)
        assert trajectory["stays_converged_step"] == lock
        if "none" in name:
            locked_base.append(lock is not None)
        # Odometry alone starts at the truth and the simulated frames are clean: it drifts little.
        if "none" in name:
            assert trajectory["vo_final_error_m"] < 0.2 * trajectory["distance_flown_m"], trajectory
        assert len(tracks["embedding_rank"]) >= 8 and 0 <= trajectory["embedding_median_rank"] <= 1
        assert trajectory["mean_step_ms"] > 0
    # The blurred flight is the same trajectory as the first base one.
    base, blurred = (np.load(out / "trajectories" / f"{n}.npz")["truth"] for n in ("demo__none__000", "demo__blur__000"))
    np.testing.assert_array_equal(base, blurred)
    assert summary["rows"][0]["locked_percent"] == 100.0 * np.mean(locked_base)
    table = (out / "summary.md").read_text()
    base_row = next(line for line in table.splitlines() if line.startswith("| demo | none | 2 "))
    assert f"| {100.0 * np.mean(locked_base):.1f}% |" in base_row, base_row
    for figure in ("fig5_demo.png", "convergence_rmse.png", "variants.png", "variant_examples.png"):
        assert (out / figure).stat().st_size > 10_000, figure
    assert yaml.safe_load((out / "config.yaml").read_text())["areas"][0]["trajectories"] == 2
    assert not list(out.glob("aerloc_flight_*")) and not list(out.rglob(".*.tmp*"))  # no leftovers

    # Resumable: a second run finds every trajectory done and runs none.
    before = (out / "trajectories" / "demo__none__000.json").stat().st_mtime_ns
    again = evaluate(tmp_path / "eval.yaml", out)
    assert again.returncode == 0, again.stderr
    assert (out / "trajectories" / "demo__none__000.json").stat().st_mtime_ns == before
    runs = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]
    assert [run["trajectories_run"] for run in runs] == [3, 0]

    published = tmp_path / "published"
    assert evaluate(tmp_path / "eval.yaml", out, "--report-only", "--publish", str(published)).returncode == 0
    assert {"summary.md", "summary.json", "config.yaml", "fig5_demo.png"} <= {p.name for p in published.iterdir()}


def test_a_kidnapped_flight_jumps_and_is_scored_for_recovery_and_confidence(executable, tmp_path):
    executable("aerloc_node")
    # 1.5 km over the demo area: it converges in the first half (and, at this seed, after the jump).
    config = {"name": "kidnap", "seed": 2, "cache": str(tmp_path / "cache"), "workers": 1, "length_km": [1.5, 1.5],
              "node_args": ["--converged-spread", "100", "--confidence-hold", "10"], "embedding_every": 0,
              "teleport": {"at_fraction": 0.5, "distance_m": [500, 700]},
              "areas": [{"dir": "demo", "grid": "demo/grid.bin", "trajectories": 1}]}
    (tmp_path / "eval.yaml").write_text(yaml.safe_dump(config))
    out = tmp_path / "out"
    result = evaluate(tmp_path / "eval.yaml", out)
    assert result.returncode == 0, result.stderr
    trajectory = json.loads((out / "trajectories" / "demo__none__000.json").read_text())
    tracks = np.load(out / "trajectories" / "demo__none__000.npz")
    k = trajectory["teleport_step"]
    truth = tracks["truth"]
    assert 500 - 10 <= np.hypot(*(truth[k, :2] - truth[k - 1, :2])) <= 700 + 10  # the jump, ± one step of flight
    assert 0.35 * trajectory["steps"] < k < 0.65 * trajectory["steps"]
    errors = np.hypot(*(tracks["estimate"][:, :2] - truth[:, :2]).T)
    flags = tracks["node_converged"]
    wrong_after = int(np.sum(flags[k:] & (errors[k:] >= 95)))
    assert trajectory["confidence"]["after_teleport"]["false"] == wrong_after
    assert trajectory["confidence"]["all"]["steps"] == trajectory["steps"] == len(tracks["spread"])
    assert np.all(tracks["spread"] > 0) and tracks["lost_probability"].min() >= 0
    # The jump breaks the odometry (it sees two unrelated frames), and a break restarts the flag's
    # 10-step hold (ConfidenceCheckParams::hold_needs_odometry): nothing is flagged for 10 steps.
    assert not tracks["odometry_valid"][k] and tracks["odometry_valid"][1:k].mean() > 0.9
    assert not flags[k:k + 10].any()
    # The node's flag needs the heaviest cluster's spread below its threshold (read here from
    # pose_t.covariance) and a quiet likelihood monitor (status_t.lost_probability), step by step
    # (up to rounding at the threshold); the cluster's weight, the monitor settling after an
    # injection and the confidence check (localiser.hpp) can clear it further.
    necessary = (tracks["spread"] < 100.0) & (tracks["lost_probability"] == 0)
    assert not np.any(flags & ~necessary & (np.abs(tracks["spread"] - 100.0) > 1e-6))
    assert flags.any() and np.any(tracks["lost_probability"][k:] > 0)  # both parts of the rule are exercised
    # status_t.estimate_log_ratio, the calibrated match at the estimate that the flag tests: known
    # from the first update on, and never ≥ 0 (the flag's min_mean_log_ratio) below a set flag.
    llr = tracks["estimate_log_ratio"]
    assert np.isfinite(llr[1:]).all() and np.all(llr[flags] >= 0)
    # Recovery after the jump, recomputed: the first step from the jump on that starts a run below
    # 95 m lasting to the end of the flight.
    after = errors[k:] >= 95
    recover = None if after[-1] else (int(np.flatnonzero(after)[-1]) + 1 if after.any() else 0)
    assert trajectory["recover_steps"] == recover
    table = (out / "summary.md").read_text()
    assert "| demo | none, after teleport |" in table and "| demo | none | 1 (" in table


def test_bad_config_is_a_one_line_error(tmp_path):
    (tmp_path / "eval.yaml").write_text(yaml.safe_dump({"areas": [{"dir": "demo", "variants": {"fog": 3}}]}))
    result = evaluate(tmp_path / "eval.yaml", tmp_path / "out")
    assert result.returncode == 1
    assert "fog" in result.stderr and len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert evaluate(tmp_path / "missing.yaml", tmp_path / "out").returncode == 1
    assert not (tmp_path / "out").exists()


def test_a_job_that_asks_for_the_node_output_keeps_every_message_the_node_wrote(executable, tmp_path):
    """bench/truth_share.py reads the particle clouds from the log a job keeps (job output_log)."""
    executable("aerloc_node")
    config = {"name": "kept", "seed": 3, "cache": str(tmp_path / "cache"), "workers": 1, "length_km": [0.2, 0.25],
              "node_args": ["--particles", "3000", "--min-particles", "1500", "--particles-channel", "CLOUD",
                            "--particles-max", "100"],
              "embedding_every": 0, "areas": [{"dir": "demo", "grid": "demo/grid.bin", "trajectories": 1}]}
    (tmp_path / "eval.yaml").write_text(yaml.safe_dump(config))
    [job] = prepare(load_eval_config(tmp_path / "eval.yaml"), tmp_path / "out", log=lambda *a: None)
    kept = tmp_path / "node.lcmlog"
    result = worker.run_trajectory({**job, "output_log": str(kept)})
    assert "error" not in result, result
    channels = [event.channel for event in lcm.EventLog(str(kept), "r")]
    assert channels.count("AERLOC_POSE") == channels.count("CLOUD") == result["poses_received"] == result["steps"] > 20
    # Without output_log the job keeps nothing beside its result.
    before = {p.name for p in tmp_path.iterdir()}
    again = worker.run_trajectory({**job, "result": str(tmp_path / "again.json")})
    assert again["poses_received"] == result["poses_received"]
    assert {p.name for p in tmp_path.iterdir()} - before == {"again.json", "again.npz"}
