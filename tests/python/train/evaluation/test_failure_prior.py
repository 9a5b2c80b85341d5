import json
import math

import numpy as np
import pytest

from train.evaluation import failure_prior
from train.evaluation.evaluate import main
from train.sim.simulate import simulate_flight


def test_exact_steps_extrapolated_one_by_one_retrace_the_flight():
    flight = simulate_flight(failure_prior.empty_area(2000.0), 200, np.random.default_rng(3))
    steps = failure_prior.body_steps(flight.x, flight.y, flight.yaw)
    assert steps.shape == (len(flight) - 1, 3)
    x, y, yaw = flight.x[0], flight.y[0], flight.yaw[0]
    for n, step in enumerate(steps):
        x, y = failure_prior.extrapolate(x, y, yaw, step, 1)
        yaw += step[2]
        assert math.hypot(x - flight.x[n + 1], y - flight.y[n + 1]) < 1e-6


def test_candidates_average_the_newest_steps():
    history = np.array([[100.0, 0.0, 1.0]] * 10 + [[8.0, 1.0, 0.2], [12.0, -1.0, -0.2]] * 10)
    priors = failure_prior.candidates(history)
    np.testing.assert_allclose(priors["hold still"], 0.0)
    np.testing.assert_allclose(priors["mean of last 1"], [12.0, -1.0, -0.2])
    np.testing.assert_allclose(priors["mean of last 10"], [10.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(priors["mean of last 20"], [10.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(priors["mean of last 1, no turn"], [12.0, -1.0, 0.0])
    assert "mean of last 1, turn shrunk" not in priors  # one step has no spread to shrink by


def test_the_shrunk_turn_keeps_a_sustained_turn_and_drops_noise():
    # m = 0.1, SE² = (0.0002 / 3) / 4: m − SE²/m (the C++ test's numbers, test_motion_model.cpp).
    assert failure_prior.shrunk_turn(np.array([0.09, 0.11, 0.10, 0.10])) == pytest.approx(0.1 - 1 / 6000)
    assert failure_prior.shrunk_turn(np.array([0.3, -0.2, 0.25, -0.15])) == 0.0
    assert failure_prior.shrunk_turn(np.zeros(5)) == 0.0


def test_the_command_writes_the_study_and_the_mean_beats_repeating_one_noisy_turn(tmp_path, capsys):
    out = tmp_path / "published" / "failure_prior"
    with pytest.raises(SystemExit) as exit_:
        main(["failure-prior", "--flights", "40", "--out", str(out)])
    assert exit_.value.code == 0
    result = json.loads(out.with_suffix(".json").read_text())
    errors = result["errors"]
    assert errors["mean of last 10"]["20"]["runs"] == 120
    # The flight model turns by N(0, 5°) per step: one step's turn repeated flies in circles.
    assert errors["mean of last 10"]["20"]["median_m"] < 0.8 * errors["mean of last 1"]["20"]["median_m"]
    assert errors["mean of last 1"]["20"]["median_m"] < errors["hold still"]["20"]["median_m"]
    # Shrinking the turn gains on this flight model's noisy turns, and keeps a sustained one,
    # which the no-turn prior flies straight out of.
    assert errors["mean of last 10, turn shrunk"]["40"]["median_m"] < errors["mean of last 10"]["40"]["median_m"]
    loiter = result["loiter_errors"]
    assert loiter["mean of last 10, turn shrunk"]["20"]["median_m"] < 1.2 * loiter["mean of last 10"]["20"]["median_m"]
    assert loiter["mean of last 10, turn shrunk"]["20"]["median_m"] < 0.2 * loiter["mean of last 10, no turn"]["20"]["median_m"]
    assert "| mean of last 10 |" in out.with_suffix(".md").read_text()
    assert "| L = 20 |" in capsys.readouterr().out


def test_the_command_refuses_an_empty_study(tmp_path):
    with pytest.raises(SystemExit, match="--flights and --runs must be at least 1"):
        main(["failure-prior", "--flights", "0", "--out", str(tmp_path / "x")])
