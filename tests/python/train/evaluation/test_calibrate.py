"""The calibrated likelihood's fit on synthetic distances with known answers (train.calibrate)."""
import math
import subprocess

import numpy as np
import pytest
import yaml

from train.evaluation import calibrate
from train.evaluation.calibrate import evaluate_llr, fit_llr, pav_non_increasing, reliability, table_text


def test_pav_is_the_non_increasing_least_squares_fit():
    np.testing.assert_allclose(pav_non_increasing(np.array([3.0, 1.0, 2.0, 0.0]), np.ones(4)), [3, 1.5, 1.5, 0])
    np.testing.assert_allclose(pav_non_increasing(np.array([1.0, 2.0]), np.array([3.0, 1.0])), [1.25, 1.25])
    already = np.array([5.0, 4.0, 4.0, -1.0])
    np.testing.assert_allclose(pav_non_increasing(already, np.ones(4)), already)


def test_the_fitted_ratio_is_monotone_floored_and_close_to_the_true_one():
    rng = np.random.default_rng(0)
    true_z, other_z = rng.normal(14, 4, 200_000), rng.normal(30, 8, 200_000)
    table = fit_llr(true_z, other_z, 64.0)
    assert np.all(np.diff(table["llr"]) <= 1e-12)
    assert table["llr"].min() == pytest.approx(table["floor"])
    # Where both have mass, the fit follows the exact log-ratio of the two normals; the floor is
    # the ratio at the 99.5th percentile of the true distances (≈ 24.3).
    exact = lambda z: (-(z - 14) ** 2 / 32 - math.log(4)) - (-(z - 30) ** 2 / 128 - math.log(8))  # noqa: E731
    assert table["floor"] == pytest.approx(exact(np.percentile(true_z, 99.5)), abs=0.3)
    for z in (10.0, 15.0, 20.0):
        assert evaluate_llr(table, np.array([z]))[0] == pytest.approx(exact(z), abs=0.15)


def test_a_calibrated_ratio_gives_a_diagonal_reliability_diagram():
    rng = np.random.default_rng(1)
    fit = fit_llr(rng.normal(14, 4, 100_000), rng.normal(30, 8, 300_000), 64.0)
    rows = reliability(fit, rng.normal(14, 4, 50_000), rng.normal(30, 8, 150_000))
    for row in rows:
        if row["count"] > 2000:
            assert row["observed"] == pytest.approx(row["predicted"], abs=0.05), row


def test_the_table_file_is_yaml_the_node_can_read(tmp_path):
    (tmp_path / "image.onnx").write_bytes(b"image")
    (tmp_path / "map.onnx").write_bytes(b"map")
    table = {"z": np.array([0.5, 1.5]), "llr": np.array([1.0, -2.0]), "floor": -2.0}
    text = table_text(table, tmp_path, {"samples": 10, "true_median": 1.0, "other_median": 2.0})
    loaded = yaml.safe_load(text)
    assert loaded["format"] == "aerloc-likelihood-1" and loaded["exponent"] > 0
    assert loaded["z"] == [0.5, 1.5] and loaded["log_likelihood_ratio"] == [1.0, -2.0]
    assert len(loaded["map_model_sha256"]) == 64


def test_the_grid_build_gets_paths_that_resolve_from_its_own_directory(tmp_path, monkeypatch):
    # The build runs in python/: relative --models/--out of the caller's directory would not resolve there.
    monkeypatch.chdir(tmp_path)
    (tmp_path / "models").mkdir()
    (tmp_path / "models" / "map.onnx").write_bytes(b"map")
    (tmp_path / "cache" / "area").mkdir(parents=True)
    (tmp_path / "cache" / "area" / "area.yaml").write_text("name: x\n")
    calls = []

    def run(command, cwd, **kwargs):
        calls.append((command, cwd))
        return subprocess.CompletedProcess(command, 0, "", "")

    monkeypatch.setattr(calibrate.subprocess, "run", run)
    area, grid = calibrate.ensure_area_and_grid(calibrate.Path("models"), calibrate.Path("cache"), 40.0, log=lambda _: None)
    (command, cwd), = calls
    value = lambda flag: calibrate.Path(command[command.index(flag) + 1])  # noqa: E731
    assert value("--models").is_absolute() and (value("--models") / "map.onnx").is_file()
    assert value("--area").is_absolute() and (value("--area") / "area.yaml").is_file()
    assert value("--out") == (tmp_path / grid).resolve() and value("--spacing") == calibrate.Path("40.0")
    assert cwd != tmp_path
