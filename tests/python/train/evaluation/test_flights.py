"""The evaluation harness's planning, configuration and summary (train.flights); the end-to-end run
through aerloc_node is tests/integration/test_evaluation_harness.py."""
from pathlib import Path

import numpy as np
import pytest
import yaml

from train.evaluation.flights.plan import ConfigError, load_eval_config, plan, trajectory_seed
from train.evaluation.flights.summary import group_summary, summarise_results
from train.evaluation.flights.tables import markdown_table

REPO_ROOT = Path(__file__).resolve().parents[4]
PAPER_CONFIG = REPO_ROOT / "python" / "train" / "configs" / "eval" / "paper.yaml"


def write_config(tmp_path, **config):
    path = tmp_path / "eval.yaml"
    path.write_text(yaml.safe_dump(config))
    return path


def test_the_paper_config_plans_100_trajectories_per_area_of_1_to_7_km():
    config = load_eval_config(PAPER_CONFIG)
    jobs = plan(config)
    assert plan(config) == jobs  # deterministic
    assert len({job["id"] for job in jobs}) == len(jobs)
    for area in config["areas"]:
        base = [job for job in jobs if job["area"] == area["name"] and job["variant"] == "none"]
        assert len(base) == 100
        lengths = np.array([job["length_m"] for job in base])
        assert lengths.min() >= 1000 and lengths.max() <= 7000 and 3500 < lengths.mean() < 4500
    # The variants fly the same trajectories as the base imagery (paired comparison).
    base = {(job["area"], job["index"]): (job["seed"], job["length_m"]) for job in jobs if job["variant"] == "none"}
    variants = [job for job in jobs if job["variant"] != "none"]
    assert variants and all(base[(job["area"], job["index"])] == (job["seed"], job["length_m"]) for job in variants)
    # Areas differ in their seeds; the base imagery of every area comes before any variant.
    assert trajectory_seed(6, "val_a", 0) != trajectory_seed(6, "val_b", 0)
    first_variant = next(i for i, job in enumerate(jobs) if job["variant"] != "none")
    assert all(job["variant"] == "none" for job in jobs[:first_variant]) and first_variant == 300
    assert {job["area"] for job in jobs[:30]} == {area["name"] for area in config["areas"]}


@pytest.mark.parametrize("config, words", [
    ({"areas": []}, "no areas"),
    ({"areas": [{"dir": "demo"}], "particles": 5}, "unknown keys particles"),
    ({"areas": [{"dir": "demo", "variants": {"fog": 5}}]}, "unknown appearance variant 'fog'"),
    ({"areas": [{"dir": "demo", "grid": "nowhere.bin"}]}, "grid not found"),
    ({"areas": [{"dir": "nowhere"}]}, "area.yaml missing"),
    ({"areas": [{"dir": "demo"}, {"dir": "demo"}]}, "appears twice"),
    ({"areas": [{"dir": "demo", "spec": "demo/spec.yaml"}]}, "either a spec"),
    ({"areas": [{"dir": "demo"}], "length_km": [3, 1]}, "length_km"),
    ({"areas": [{"dir": "demo"}], "teleport": {"at": 0.5}}, "teleport takes"),
    ({"areas": [{"dir": "demo"}], "teleport": {"at_fraction": 1.5}}, "at_fraction"),
    ({"areas": [{"dir": "demo"}], "teleport": {"distance_m": [3000, 2000]}}, "distance_m"),
])
def test_bad_configs_are_rejected(tmp_path, config, words):
    with pytest.raises(ConfigError, match=words):
        load_eval_config(write_config(tmp_path, **config))


def test_training_tiles_are_refused(tmp_path):
    spec = yaml.safe_load((REPO_ROOT / "demo" / "spec.yaml").read_text())
    spec["tiles"] = ["train/1.jpg"] + spec["tiles"][1:]
    (tmp_path / "spec.yaml").write_text(yaml.safe_dump(spec))
    with pytest.raises(ConfigError, match="val tiles only"):
        load_eval_config(write_config(tmp_path, areas=[{"spec": str(tmp_path / "spec.yaml")}]))


def result(converged_step, rmse=40.0, yaw=4.0, steps=600, lock_delay=30):
    """One trajectory's metrics: the paper's first pass at converged_step, locked lock_delay later."""
    locked = converged_step + lock_delay if converged_step is not None else None
    return {"steps": steps, "distance_flown_m": 3000.0, "converged_step": converged_step,
            "stays_converged_step": locked, "rmse_m": rmse if converged_step is not None else None,
            "yaw_rmse_deg": yaw if converged_step is not None else None,
            "rmse_stays_m": rmse / 2 if locked is not None else None,
            "yaw_rmse_stays_deg": yaw / 2 if locked is not None else None,
            "loss_of_lock_fraction": 0.1 if locked is not None else None,
            "lost_fraction_after_convergence": 0.0 if converged_step is not None else None,
            "mean_error_m": 100.0, "final_error_m": 30.0, "vo_final_error_m": 80.0, "vo_drift_percent": 2.0,
            "vo_rmse_m": 50.0, "odometry_failures": 6, "embedding_median_rank": 0.01, "embedding_top1_percent": 0.5,
            "flag_wrong_fraction": 0.1, "mean_step_ms": 12.0}


def test_group_summary_counts_convergence_as_the_paper():
    results = [result(50), result(150), result(250, rmse=80.0, yaw=9.0), result(None), {"id": "x", "error": "boom"}]
    summary = group_summary(results)
    assert summary["trajectories"] == 4 and summary["failed_runs"] == 1
    assert summary["converged_percent"] == 75.0 and summary["within_200_percent"] == 50.0
    assert summary["median_rmse_m"] == 40.0 and summary["median_yaw_rmse_deg"] == 4.0
    assert summary["median_converged_step"] == 150.0
    assert summary["odometry_failure_percent"] == pytest.approx(100 * 24 / 2400)


def test_summary_table_sits_beside_the_paper_and_the_targets(tmp_path):
    config = load_eval_config(write_config(tmp_path, areas=[{"dir": "demo", "trajectories": 4}]))
    jobs = plan(config)
    import json

    for job, item in zip(jobs, [result(50), result(120), result(None), result(300)]):
        job["result"] = str(tmp_path / f"{job['id']}.json")
        Path(job["result"]).write_text(json.dumps(item))
    summary = summarise_results(config, jobs)
    overall = summary["overall"]
    assert overall["converged_percent"] == 75.0 and overall["locked_percent"] == 75.0
    # Locked 30 steps after the first pass: 120 → 150 is within 200 steps, 50 → 80 too, 300 → 330 not.
    assert overall["locked_within_200_percent"] == 50.0 and overall["median_lock_step"] == 150.0
    assert overall["median_rmse_locked_m"] == 20.0 and overall["median_loss_of_lock"] == pytest.approx(0.1)
    assert summary["targets"]["locked_percent"] == {"target": 90.0, "value": 75.0, "met": False}
    assert summary["targets"]["median_rmse_locked_m"]["met"] is True
    assert summary["targets"]["median_yaw_rmse_locked_deg"]["met"] is True
    table = markdown_table(summary)
    assert "78.2%" in table and "61.4%" in table
    assert "| demo | none | 4 (3.0) | 75.0% | 50.0% | 150 | 20.0 | 2.0 | 10.0% | 75.0% | 50.0% | 40.0 |" in table


def test_grids_are_cached_per_model_and_grid_parameters(tmp_path):
    from train.grid import build as grid
    from train.evaluation.flights.plan import grid_label

    default, arguments = grid_label()
    assert arguments == [] and default == f"{grid.DEFAULT_SPACING_M:g}m-{grid.DEFAULT_ORIENTATIONS}-{grid.DEFAULT_DTYPE}"
    label, arguments = grid_label({"spacing": 50, "orientations": 8})
    assert label == f"50m-8-{grid.DEFAULT_DTYPE}" and arguments == ["--spacing", "50", "--orientations", "8"]
    with pytest.raises(ConfigError, match="grid_args"):
        load_eval_config(write_config(tmp_path, areas=[{"dir": "demo"}], grid_args={"threads": 2}))


def test_the_kidnapped_configs_jump_2_to_3_km_half_way_with_and_without_recovery():
    configs = REPO_ROOT / "python" / "train" / "configs" / "eval"
    on, off = (load_eval_config(configs / name) for name in ("kidnapped.yaml", "kidnapped_recovery_off.yaml"))
    assert on["teleport"] == off["teleport"] == {"at_fraction": 0.5, "distance_m": [2000.0, 3000.0]}
    assert on["node_args"] == [] and off["node_args"] == ["--recovery", "off"]
    assert [(job["seed"], job["length_m"]) for job in plan(on)] == [(job["seed"], job["length_m"]) for job in plan(off)]


def test_confidence_and_kidnapping_are_summarised_per_group(tmp_path):
    from train.evaluation.flights.tables import confidence_table

    def kidnapped(false_before, false_after, recovered, recover_steps, tracking=True):
        item = result(50)
        item.update(teleport_step=400, teleport_m=2500.0, steps_after_teleport=200, tracking_at_teleport=tracking,
                    recovered=recovered, recover_steps=recover_steps, first_below_after_teleport_steps=recover_steps,
                    flag_held_after_teleport_steps=6,
                    confidence={"all": {"steps": 600, "flagged": 100, "false": false_before + false_after, "true": 80,
                                        "below": 400},
                                "before_teleport": {"steps": 400, "flagged": 60, "false": false_before, "true": 60,
                                                    "below": 300},
                                "after_teleport": {"steps": 200, "flagged": 40, "false": false_after, "true": 20,
                                                   "below": 100}})
        return item

    items = [kidnapped(0, 6, True, 120), kidnapped(0, 14, True, 180), kidnapped(5, 5, False, None),
             kidnapped(0, 0, False, None, tracking=False)]
    summary = group_summary(items)
    k = summary["kidnapped"]
    assert k["trajectories"] == 4 and k["tracking_at_teleport_percent"] == 75.0
    assert k["recovered_percent"] == 50.0 and k["recovered_of_tracking_percent"] == pytest.approx(200 / 3)
    assert k["recover_steps"] == [135.0, 150.0, 165.0]
    after, before = summary["confidence"]["after_teleport"], summary["confidence"]["before_teleport"]
    assert after["false_trajectories_percent"] == 75.0 and after["false_steps_percent"] == 100 * 25 / 800
    assert before["false_trajectories_percent"] == 25.0 and before["flagged_wrong_percent"] == 100 * 5 / 240
    assert summary["confidence"]["all"]["true_confidence_percent"] == 100 * 320 / 1600
    assert group_summary([result(50)])["kidnapped"] is None and group_summary([result(50)])["confidence"] == {}
    table = confidence_table({"rows": [{"area": "demo", "variant": "none", **summary}], "overall": None})
    assert "| demo | none, after teleport | 800 | 20.0% | 75.0% | 3.12% |" in table
    assert "| demo | none | 4 (2500 m) | 200 | 75.0% | 50.0% | 66.7% | 150 [135–165] | 6 |" in table


def test_the_spread_sweep_replays_the_flag_at_other_thresholds(tmp_path):
    from train.evaluation.flights.summary import spread_sweep

    truth = np.zeros((6, 3))
    # Errors 10, 10, 10, 500, 500, 10 m; spreads 40, 70, 40, 40, 120, 40 m; the monitor says lost at
    # step 2; the wrong step 3's cluster holds only 60 % of the weight.
    estimate = truth + np.array([[10, 0, 0]] * 3 + [[500, 0, 0]] * 2 + [[10, 0, 0]])
    np.savez(tmp_path / "a.npz", truth=truth, estimate=estimate, spread=np.array([40, 70, 40, 40, 120, 40.0]),
             lost_probability=np.array([0, 0, 0.3, 0, 0, 0.0]), cluster_weight=np.array([0.9, 0.9, 0.9, 0.6, 0.9, 0.9]))
    np.savez(tmp_path / "old.npz", truth=truth, estimate=estimate)  # from before the per-step state: skipped
    (tmp_path / "a.json").write_text("{}")
    sweep = spread_sweep([{"result": str(tmp_path / "a.json")}, {"result": str(tmp_path / "old.json")}])
    assert sweep["trajectories"] == 1 and sweep["steps"] == 6
    rows = {row["threshold_m"]: row for row in sweep["rows"] if row["min_weight"] == 0}
    # T = 60: flagged at steps 0, 3, 5 (not 1: spread 70; not 2: lost); step 3 is 500 m off.
    assert rows[60]["flagged_steps_percent"] == pytest.approx(50.0)
    assert rows[60]["false_steps_percent"] == pytest.approx(100 / 6) and rows[60]["false_trajectories_percent"] == 100.0
    assert rows[60]["flagged_wrong_percent"] == pytest.approx(100 / 3)
    assert rows[60]["true_confidence_percent"] == pytest.approx(50.0)  # 2 of the 4 steps below 95 m
    assert rows[30]["flagged_steps_percent"] == 0.0 and rows[30]["flagged_wrong_percent"] is None
    assert rows[100]["true_confidence_percent"] == pytest.approx(75.0)  # all but the lost step
    assert sweep["spread_quartiles_m"]["above_95"] == [60.0, 80.0, 100.0]
    weighted = {row["threshold_m"]: row for row in sweep["rows"] if row["min_weight"] == 0.7}
    assert weighted[60]["flagged_steps_percent"] == pytest.approx(100 / 3)  # steps 0 and 5: step 3 is too light
    assert weighted[60]["flagged_wrong_percent"] == 0.0
    assert sweep["segments"] == {}  # no teleport
    (tmp_path / "a.json").write_text('{"teleport_step": 3}')
    sweep = spread_sweep([{"result": str(tmp_path / "a.json")}])
    before, after = ({row["threshold_m"]: row for row in sweep["segments"][name] if row["min_weight"] == 0}
                     for name in ("before_teleport", "after_teleport"))
    assert before[60]["flagged_steps_percent"] == pytest.approx(100 / 3) and before[60]["false_steps_percent"] == 0.0
    assert after[60]["false_steps_percent"] == pytest.approx(100 / 3) and after[60]["true_confidence_percent"] == 100.0


def test_the_embedding_diagnostic_crops_the_frame_as_the_node_does(monkeypatch):
    """cpp/src/embedder.cpp: the centre square of side footprint / metres-per-pixel, then resized."""
    from types import SimpleNamespace

    from train.evaluation.flights import worker

    seen = []

    class Session:
        def get_inputs(self):
            return [SimpleNamespace(name="image")]

        def run(self, _, feeds):
            seen.append(feeds["image"])
            return [np.zeros((len(feeds["image"]), 4), np.float32)]

    monkeypatch.setattr(worker, "_image_session", lambda model: Session())
    frame = np.zeros((128, 128, 3), np.uint8)
    frame[32:96, 32:96] = 200  # the centre 64 px: what a 2× higher aircraft's footprint covers
    grid = SimpleNamespace(input_px=32, footprint_m=115.2, interpolate=lambda x, y, yaw: np.ones(4, np.float32))
    flight = SimpleNamespace(x=np.zeros(2), y=np.zeros(2), yaw=np.zeros(2))
    grid_flat = np.zeros((10, 4), np.float32)
    mpp = np.array([115.2 / 64, 115.2 / 128])  # frame 0: footprint = 64 px; frame 1: the whole frame
    worker.embedding_diagnostic(np.stack([frame, frame]), flight, grid, grid_flat, "model.onnx", 1, mpp)
    images = seen[0]
    assert images.shape == (2, 3, 32, 32)
    assert np.all(images[0] == 200)  # only the centre square
    assert images[1].min() == 0 and images[1].max() == 200  # the whole frame, border included
