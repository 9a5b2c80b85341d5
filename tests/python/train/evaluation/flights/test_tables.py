"""train.evaluation.flights.tables: the headline table beside the paper's numbers and the targets."""
import json
from pathlib import Path

import pytest

from tests.python.train.evaluation.flights.conftest import result, write_config
from train.evaluation.flights.config import load_eval_config
from train.evaluation.flights.plan import plan
from train.evaluation.flights.summary import summarise_results
from train.evaluation.flights.tables import markdown_table


def test_summary_table_sits_beside_the_paper_and_the_targets(tmp_path):
    config = load_eval_config(write_config(tmp_path, areas=[{"dir": "demo", "trajectories": 4}]))
    jobs = plan(config)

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
