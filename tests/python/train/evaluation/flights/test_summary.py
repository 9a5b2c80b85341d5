"""train.evaluation.flights.summary: per-group summaries, confidence, kidnapping and the spread sweep."""
import numpy as np
import pytest

from tests.python.train.evaluation.flights.conftest import result
from train.evaluation.flights.summary import group_summary, spread_sweep
from train.evaluation.flights.tables import confidence_table


def test_group_summary_counts_convergence_as_the_paper():
    results = [result(50), result(150), result(250, rmse=80.0, yaw=9.0), result(None), {"id": "x", "error": "boom"}]
    summary = group_summary(results)
    assert summary["trajectories"] == 4 and summary["failed_runs"] == 1
    assert summary["converged_percent"] == 75.0 and summary["within_200_percent"] == 50.0
    assert summary["median_rmse_m"] == 40.0 and summary["median_yaw_rmse_deg"] == 4.0
    assert summary["median_converged_step"] == 150.0
    assert summary["odometry_failure_percent"] == pytest.approx(100 * 24 / 2400)


def test_confidence_and_kidnapping_are_summarised_per_group(tmp_path):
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
