"""train.evaluation.flights.plan: the plan of trajectories and the grid cache label (the configs'
checks: test_config.py; the end-to-end run through aerloc_node is
tests/integration/test_evaluation_harness.py)."""
import numpy as np
import pytest

from tests.python.train.evaluation.flights.conftest import PAPER_CONFIG, REPO_ROOT, write_config
from train.evaluation.flights.config import ConfigError, load_eval_config
from train.evaluation.flights.plan import grid_label, plan, snapshot_models, trajectory_seed
from train.grid import build as grid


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


def test_grids_are_cached_per_model_and_grid_parameters(tmp_path):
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


def test_the_cameras_config_flies_the_controls_trajectories_with_real_cameras():
    config = load_eval_config(REPO_ROOT / "python" / "train" / "configs" / "eval" / "cameras.yaml")
    jobs = plan(config)
    control = {job["index"]: (job["seed"], job["length_m"]) for job in jobs if job["variant"] == "none"}
    assert len(control) == 10 and all(job["camera"] == {"footprint_m": 115.2, "image_px": 128}
                                      for job in jobs if job["variant"] == "none")
    cameras = {job["variant"]: job["camera"] for job in jobs if job["variant"] != "none"}
    assert all(camera["model"] == "pinhole" for camera in cameras.values())
    assert all(control[job["index"]] == (job["seed"], job["length_m"]) and job["operations"] == "none"
               for job in jobs if job["variant"] != "none")
    sizes = {(camera["width"], camera["height"]) for camera in cameras.values()}
    assert {(96, 96), (1280, 720)} <= sizes
    tilts = {(camera["tilt_walk_deg"], camera["attitude_input"]) for camera in cameras.values()}
    assert {(t, a) for t in (5, 10, 20) for a in (True, False)} <= tilts
    assert any(camera["k1"] for camera in cameras.values()) and any(camera["motion_blur_px"] for camera in cameras.values())
    assert cameras["tilt_10_attitude"]["tilt_step_deg"] == 2.0  # a fifth of the bound by default


def test_a_resumed_run_keeps_its_models_and_refuses_other_ones(tmp_path):
    source = tmp_path / "models"
    source.mkdir()
    for name in ("image.onnx", "map.onnx", "model.yaml", "likelihood.yaml"):
        (source / name).write_bytes(name.encode())
    config = {"models": str(source), "terrain_map": False}
    out = tmp_path / "run"
    snapshot = snapshot_models(config, out)
    assert sorted(p.name for p in snapshot.iterdir()) == ["image.onnx", "likelihood.yaml", "map.onnx", "model.yaml"]
    assert snapshot_models(config, out) == snapshot  # the same models: resumed
    (source / "map.onnx").write_bytes(b"retrained")
    with pytest.raises(ValueError, match="run of other models.*map.onnx differs"):
        snapshot_models(config, out)
    assert (snapshot / "map.onnx").read_bytes() == b"map.onnx"  # the run's snapshot is left as it was
