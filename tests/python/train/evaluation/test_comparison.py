import json

import pytest
import yaml

from train.evaluation.comparison import (ComparisonError, comparison_rows, load_comparison_config, markdown,
                                         run_config)
from train.evaluation.flights.config import load_eval_config


def write_config(tmp_path, **overrides):
    config = {"name": "cmp", "measurements": ["embedding", "brief"], "odometry": ["homography", "flow"],
              "base": {"seed": 3, "areas": [{"spec": "python/train/configs/areas/val_a.yaml", "trajectories": 2}]}}
    config.update(overrides)
    path = tmp_path / "cmp.yaml"
    path.write_text(yaml.safe_dump(config))
    return path


def test_each_pair_is_the_base_with_the_node_kinds_and_terrain_maps_only_where_needed(tmp_path):
    config = load_comparison_config(write_config(tmp_path, measurement_args={"brief": ["--sharpness", 9]}))
    embedding = run_config(config, "embedding", "flow")
    brief = run_config(config, "brief", "homography")
    assert embedding["node_args"] == ["--measurement", "embedding", "--odometry", "flow"]
    assert brief["node_args"] == ["--measurement", "brief", "--odometry", "homography", "--sharpness", "9"]
    assert embedding["terrain_map"] is False and brief["terrain_map"] is True
    assert embedding["seed"] == brief["seed"] == 3  # the same trajectories
    assert config["base"].get("node_args") is None  # the base is not modified
    # Every generated run is a valid eval config for the harness.
    path = tmp_path / "run.yaml"
    path.write_text(yaml.safe_dump(brief))
    assert load_eval_config(path)["node_args"][2:4] == ["--odometry", "homography"]


@pytest.mark.parametrize("overrides, message", [
    ({"measurements": ["sonar"]}, "measurements"),
    ({"odometry": []}, "odometry"),
    ({"base": {"node_args": ["--measurement", "brief"]}}, "must not choose"),
    ({"extra": 1}, "comparison config has"),
    ({"measurement_args": {"object-counts": ["--sharpness", "2"]}}, "measurement_args"),
])
def test_bad_configs_are_refused_with_the_reason(tmp_path, overrides, message):
    with pytest.raises(ComparisonError, match=message):
        load_comparison_config(write_config(tmp_path, **overrides))


def test_table_has_a_row_per_finished_pair_in_config_order(tmp_path):
    config = load_comparison_config(write_config(tmp_path))
    for name, converged in (("brief_flow", 10.0), ("embedding_homography", 90.0)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "summary.json").write_text(json.dumps(
            {"overall": {"trajectories": 20, "locked_percent": converged / 2, "converged_percent": converged,
                         "mean_step_ms": 12.5}}))
    rows = comparison_rows(config, tmp_path)
    assert [(r["measurement"], r["odometry"]) for r in rows] == [("embedding", "homography"), ("brief", "flow")]
    assert rows[1]["converged_percent"] == 10.0 and rows[1]["median_rmse_m"] is None
    text = markdown(rows)
    assert "| embedding | homography | 20 | 45.0 | – | – | 90.0 |" in text  # locked first, then the paper's
    assert "| brief | flow | 20 | 5.0 | – | – | 10.0 |" in text
    assert "BRIEF" in text  # the legend explains the kinds that appear
