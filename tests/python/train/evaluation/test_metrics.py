"""Metrics on synthetic tracks with known answers (train.evaluation.metrics)."""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from train.evaluation.metrics import (CONVERGED_M, LOCK_STEPS, confidence_metrics, dead_reckoning,
                                      first_below_step, first_converged_step, first_lock_step,
                                      recovery_metrics, rmse_after, trajectory_metrics, yaw_errors_deg)


def straight_truth(steps, speed=5.0, yaw=0.3):
    t = np.arange(steps)
    return {"utime": 1_000_000 * t, "x": 100 + speed * t * math.cos(yaw), "y": 200 + speed * t * math.sin(yaw),
            "yaw": np.full(steps, yaw)}


def offset_estimate(truth, offsets_m, yaw_offset_deg=0.0):
    """An estimate displaced north of the truth by offsets_m[i] at step i."""
    return np.stack([truth["x"], truth["y"] + offsets_m, truth["yaw"] + math.radians(yaw_offset_deg)], 1)


def test_convergence_step_and_rmse_after_it():
    truth = straight_truth(300)
    offsets = np.concatenate([np.full(120, 800.0), np.full(180, 40.0)])  # localised at step 120
    estimate = offset_estimate(truth, offsets, yaw_offset_deg=6.0)
    metrics = trajectory_metrics(truth, estimate, vo=offset_estimate(truth, np.linspace(0, 300, 300)))
    assert metrics["converged_step"] == 120 and metrics["stays_converged_step"] == 120
    assert metrics["rmse_m"] == pytest.approx(40.0)
    assert metrics["yaw_rmse_deg"] == pytest.approx(6.0)
    assert metrics["lost_fraction_after_convergence"] == 0.0
    assert metrics["final_error_m"] == pytest.approx(40.0)
    assert metrics["mean_error_m"] == pytest.approx((120 * 800 + 180 * 40) / 300)
    assert metrics["vo_final_error_m"] == pytest.approx(300.0)
    assert metrics["distance_flown_m"] == pytest.approx(5.0 * 299)
    assert metrics["vo_drift_percent"] == pytest.approx(100 * 300 / (5.0 * 299))
    # The VO RMSE covers the same window as the filter's (steps 120…299).
    assert metrics["vo_rmse_m"] == pytest.approx(math.sqrt(np.mean(np.linspace(0, 300, 300)[120:] ** 2)))


def test_paper_convergence_is_the_first_drop_below_95_m():
    errors = np.array([500, 90, 300, 80, 60, 50.0])
    assert first_below_step(errors) == 1  # the paper: "drops below 95 m"
    assert first_converged_step(errors) == 3  # the demo's stricter reading: stays below
    truth = straight_truth(6)
    metrics = trajectory_metrics(truth, offset_estimate(truth, errors), offset_estimate(truth, np.zeros(6)))
    assert metrics["converged_step"] == 1 and metrics["stays_converged_step"] == 3
    assert metrics["lost_fraction_after_convergence"] == pytest.approx(1 / 5)
    assert metrics["rmse_m"] == pytest.approx(math.sqrt(np.mean(errors[1:] ** 2)))


def test_never_converged_has_no_rmse():
    truth = straight_truth(50)
    metrics = trajectory_metrics(truth, offset_estimate(truth, np.full(50, CONVERGED_M + 0.5)), offset_estimate(truth, np.zeros(50)))
    assert metrics["converged_step"] is None and metrics["stays_converged_step"] is None
    assert metrics["rmse_m"] is None and metrics["yaw_rmse_deg"] is None
    assert rmse_after(np.ones(3), None) is None and rmse_after(np.ones(3), 3) is None


def test_yaw_error_wraps_around():
    truth = {"yaw": np.radians([179.0, -170.0, 0.0])}
    estimate = np.zeros((3, 3))
    estimate[:, 2] = np.radians([-179.0, 170.0, 350.0])
    np.testing.assert_allclose(yaw_errors_deg(estimate, truth), [2.0, 20.0, 10.0], atol=1e-9)


def test_dead_reckoning_integrates_body_frame_odometry():
    truth = {"utime": np.array([0, 1, 2, 3]), "x": np.array([10.0, 0, 0, 0]), "y": np.array([20.0, 0, 0, 0]),
             "yaw": np.array([math.pi / 2, 0, 0, 0])}
    step = lambda forward, left, dyaw, valid=True: SimpleNamespace(valid=valid, forward=forward, left=left, dyaw=dyaw)  # noqa: E731
    odometry = {1: step(5.0, 0.0, math.pi / 2), 2: step(0.0, 2.0, 0.0), 3: step(9.0, 9.0, 1.0, valid=False)}
    track = dead_reckoning(truth, odometry)
    # Facing north, 5 m forward → north; then facing west, 2 m to the left → south.
    np.testing.assert_allclose(track[1], [10.0, 25.0, math.pi], atol=1e-9)
    np.testing.assert_allclose(track[2, :2], [10.0, 23.0], atol=1e-9)
    np.testing.assert_allclose(track[3], track[2])  # invalid odometry: no motion


def test_confidence_counts_flags_against_the_truth_before_and_after_a_jump():
    errors = np.array([500, 80, 40, 30, 2000, 1800, 60, np.nan])
    flags = np.array([1, 0, 1, 1, 1, 0, 1, 1], bool)
    whole = confidence_metrics(errors, flags)
    assert whole == {"all": {"steps": 8, "flagged": 6, "false": 3, "true": 3, "below": 4}}  # NaN: no pose, not below
    split = confidence_metrics(errors, flags, teleport_step=4)
    assert split["before_teleport"] == {"steps": 4, "flagged": 3, "false": 1, "true": 2, "below": 3}
    assert split["after_teleport"] == {"steps": 4, "flagged": 3, "false": 2, "true": 1, "below": 1}


def test_recovery_after_a_jump_is_the_strict_convergence_from_the_jump():
    errors = np.array([40, 30, 2500, 2400, 90, 300, 60, 50, 40])
    flags = np.array([1, 1, 1, 1, 0, 0, 0, 1, 1], bool)
    got = recovery_metrics(errors, flags, teleport_step=2)
    assert got["tracking_at_teleport"] and got["steps_after_teleport"] == 7
    assert got["recovered"] and got["recover_steps"] == 4  # below 95 m from index 6 on, 4 steps after the jump
    assert got["first_below_after_teleport_steps"] == 2  # the chance pass at 90 m
    assert got["flag_held_after_teleport_steps"] == 2
    lost = recovery_metrics(np.array([200, 2500, 80, 120]), np.zeros(4, bool), teleport_step=1)
    assert not lost["recovered"] and lost["recover_steps"] is None and not lost["tracking_at_teleport"]


def test_lock_is_the_stretch_below_95_m_to_the_end_and_loss_counts_from_the_first_lock():
    # A chance pass (5 steps), a first lock of 30 steps, a loss of 10 steps, then locked to the end.
    errors = np.concatenate([np.full(10, 900.0), np.full(5, 50.0), np.full(10, 900.0), np.full(30, 20.0),
                             np.full(10, 400.0), np.full(45, 30.0)])
    assert first_lock_step(errors) == 25  # not the 5-step pass at 10
    assert first_lock_step(np.array([900.0, 10.0, 10.0])) == 1  # a run cut short by the end counts
    assert first_lock_step(np.full(3, 900.0)) is None
    assert first_lock_step(np.concatenate([np.full(LOCK_STEPS - 1, 10.0), [900.0, 900.0]])) is None
    truth = straight_truth(len(errors))
    metrics = trajectory_metrics(truth, offset_estimate(truth, errors, yaw_offset_deg=2.0),
                                 offset_estimate(truth, np.zeros(len(errors))))
    assert metrics["converged_step"] == 10  # the paper's first pass
    assert metrics["stays_converged_step"] == 65  # locked from here to the end
    assert metrics["rmse_stays_m"] == pytest.approx(30.0)
    assert metrics["yaw_rmse_stays_deg"] == pytest.approx(2.0)
    assert metrics["first_lock_step"] == 25
    assert metrics["loss_of_lock_fraction"] == pytest.approx(10 / 85)
    never = trajectory_metrics(truth, offset_estimate(truth, np.full(len(errors), 500.0)),
                               offset_estimate(truth, np.zeros(len(errors))))
    assert never["first_lock_step"] is None and never["loss_of_lock_fraction"] is None
