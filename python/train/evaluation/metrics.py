"""Localisation metrics shared by the demo (train.demo) and the evaluation harness (train.flights).

Definitions follow paper 1, §VI:
- error: distance between the estimated and the true position at each step (the paper's
  "mean localisation error" when averaged over trajectories at a step);
- a trajectory has converged ("localised") at the first step where its error drops below
  CONVERGED_M = 95 m (the size of a tile); :func:`first_below_step`;
- the stricter reading, used by the demo: the first step from which the error *stays* below
  95 m until the end; :func:`first_converged_step`;
- RMSE of position and of yaw over the steps from convergence to the end; :func:`rmse_after`.

The headline columns of the harness (issue 14) are stricter than the paper's first pass, which
also counts a still-wide cloud whose mean happens to cross the truth:
- *locked*: below 95 m from some step to the end of the flight (:func:`first_converged_step`),
  that step, and the position and yaw RMSE from it;
- *loss of lock*: the share of the steps after the first lock (the first run of LOCK_STEPS
  steps below 95 m, :func:`first_lock_step`) that are ≥ 95 m off.
Visual odometry alone is the node's odometry integrated from the true initial pose
(:func:`dead_reckoning`).
"""
from __future__ import annotations

import math

import numpy as np

from ..core.geometry import wrap_angle

CONVERGED_M = 95.0  # paper 1, §VI: a trajectory is localised when its error drops below 95 m
LOCK_STEPS = 20     # a first lock: this many consecutive steps below 95 m (20 s at 1 step/s)


def dead_reckoning(truth: dict, odometry: dict) -> np.ndarray:
    """Visual odometry alone, integrated from the true initial pose (zero motion where it failed).

    ``odometry`` maps image utime → an object with valid, forward, left, dyaw (aerloc.odometry_t).
    Returns N×3 (x, y, yaw)."""
    x, y, yaw = truth["x"][0], truth["y"][0], truth["yaw"][0]
    track = [(x, y, yaw)]
    for utime in truth["utime"][1:].astype(np.int64):
        step = odometry.get(int(utime))
        if step is not None and step.valid:
            x += math.cos(yaw) * step.forward - math.sin(yaw) * step.left
            y += math.sin(yaw) * step.forward + math.cos(yaw) * step.left
            yaw = wrap_angle(yaw + step.dyaw)
        track.append((x, y, yaw))
    return np.array(track)


def first_converged_step(errors: np.ndarray, threshold: float = CONVERGED_M) -> int | None:
    """First step from which the error stays below ``threshold`` until the end (None: never)."""
    above = np.flatnonzero(~(np.asarray(errors) < threshold))
    if len(above) == 0:
        return 0
    return int(above[-1]) + 1 if above[-1] + 1 < len(errors) else None


def first_below_step(errors: np.ndarray, threshold: float = CONVERGED_M) -> int | None:
    """The paper's convergence step: the first step whose error is below ``threshold`` (None: never)."""
    below = np.flatnonzero(np.asarray(errors) < threshold)
    return int(below[0]) if len(below) else None


def first_lock_step(errors: np.ndarray, threshold: float = CONVERGED_M, run: int = LOCK_STEPS) -> int | None:
    """First step that starts ``run`` consecutive steps below ``threshold`` (or a shorter run that
    lasts to the end of the flight); None: never."""
    below = np.asarray(errors) < threshold
    count = 0
    for step, ok in enumerate(below):
        count = count + 1 if ok else 0
        if count == run or (ok and step == len(below) - 1):
            return step - count + 1
    return None


def position_errors(estimate: np.ndarray, truth: dict) -> np.ndarray:
    """Per-step distance (m) between an N×≥2 estimate and the truth; NaN where no estimate."""
    return np.hypot(estimate[:, 0] - truth["x"], estimate[:, 1] - truth["y"])


def yaw_errors_deg(estimate: np.ndarray, truth: dict) -> np.ndarray:
    """Per-step absolute yaw error in degrees, wrapped to [0, 180]."""
    return np.abs(np.degrees(wrap_angle(estimate[:, 2] - truth["yaw"])))


def rmse_after(values: np.ndarray, start: int | None) -> float | None:
    """Root mean square of ``values[start:]`` (None when start is None or nothing is left)."""
    if start is None or start >= len(values):
        return None
    tail = np.asarray(values[start:], dtype=float)
    return float(np.sqrt(np.nanmean(tail ** 2)))


def estimate_track(truth: dict, poses: dict) -> np.ndarray:
    """N×3 (x, y, yaw) of the node's poses at the truth's utimes (NaN where a pose is missing)."""
    return np.array([(poses[u].x, poses[u].y, poses[u].yaw) if u in poses else (np.nan,) * 3
                     for u in map(int, truth["utime"].astype(np.int64))])


def trajectory_metrics(truth: dict, estimate: np.ndarray, vo: np.ndarray) -> dict:
    """The paper's per-trajectory numbers for one flight: convergence, RMSE after it, and the
    same errors for visual odometry alone."""
    errors, yaw_errors = position_errors(estimate, truth), yaw_errors_deg(estimate, truth)
    vo_errors, vo_yaw_errors = position_errors(vo, truth), yaw_errors_deg(vo, truth)
    converged = first_below_step(errors)
    distance = float(np.hypot(np.diff(truth["x"]), np.diff(truth["y"])).sum())
    after = errors[converged:] if converged is not None else np.array([])
    locked, first_lock = first_converged_step(errors), first_lock_step(errors)
    return {
        "steps": int(len(errors)),
        "distance_flown_m": distance,
        "converged_step": converged,
        "stays_converged_step": first_converged_step(errors),
        "rmse_m": rmse_after(errors, converged),
        "yaw_rmse_deg": rmse_after(yaw_errors, converged),
        # The same from the strict convergence step on (tracking accuracy once locked).
        "rmse_stays_m": rmse_after(errors, locked),
        "yaw_rmse_stays_deg": rmse_after(yaw_errors, locked),
        "first_lock_step": first_lock,
        "loss_of_lock_fraction": (float(np.mean(~(errors[first_lock:] < CONVERGED_M)))
                                  if first_lock is not None else None),
        # After convergence, the share of steps back above 95 m (the filter lost track).
        "lost_fraction_after_convergence": float(np.mean(after >= CONVERGED_M)) if len(after) else None,
        "mean_error_m": float(np.nanmean(errors)),
        "final_error_m": float(errors[-1]),
        "final_yaw_error_deg": float(yaw_errors[-1]),
        "vo_mean_error_m": float(np.mean(vo_errors)),
        "vo_final_error_m": float(vo_errors[-1]),
        "vo_final_yaw_error_deg": float(vo_yaw_errors[-1]),
        # The same window as the filter's RMSE (or the whole flight when it never converged).
        "vo_rmse_m": rmse_after(vo_errors, converged if converged is not None else 0),
        "vo_drift_percent": float(100 * vo_errors[-1] / distance) if distance > 0 else None,
    }


def confidence_metrics(errors: np.ndarray, flags: np.ndarray, teleport_step: int | None = None) -> dict:
    """How far the node's ``converged`` flag can be trusted: per segment (the whole flight, and
    with a teleport the steps before and from it), the steps, the flagged steps, the *false*
    ones (flagged while the error is ≥ 95 m or unknown: false confidence), the *true* ones
    (flagged and below 95 m) and the steps below 95 m (true confidence = true / below)."""
    errors, flags = np.asarray(errors, dtype=float), np.asarray(flags, dtype=bool)
    segments = {"all": slice(None)}
    if teleport_step is not None:
        segments.update(before_teleport=slice(None, teleport_step), after_teleport=slice(teleport_step, None))
    out = {}
    for name, window in segments.items():
        e, f = errors[window], flags[window]
        below = e < CONVERGED_M  # NaN (no pose) is not below
        out[name] = {"steps": int(len(e)), "flagged": int(f.sum()), "false": int((f & ~below).sum()),
                     "true": int((f & below).sum()), "below": int(below.sum())}
    return out


def recovery_metrics(errors: np.ndarray, flags: np.ndarray, teleport_step: int) -> dict:
    """A kidnapped aircraft (the truth jumped at ``teleport_step``): it *recovered* when, from
    the jump on, the error drops below 95 m and stays below to the end: the strict convergence
    (:func:`first_converged_step`) of the errors from the jump; ``recover_steps`` counts steps
    from the jump to the first step of that final stretch. Also: was it tracking (< 95 m) just
    before the jump, the paper's looser first drop below 95 m after it, and how many steps the
    flag stayed set after the jump (the node cannot know before its observations disagree)."""
    after, flags_after = np.asarray(errors[teleport_step:]), np.asarray(flags[teleport_step:], dtype=bool)
    recover = first_converged_step(after)
    cleared = np.flatnonzero(~flags_after)
    return {"teleport_step": int(teleport_step),
            "tracking_at_teleport": bool(teleport_step > 0 and errors[teleport_step - 1] < CONVERGED_M),
            "steps_after_teleport": int(len(after)),
            "recovered": recover is not None, "recover_steps": recover,
            "first_below_after_teleport_steps": first_below_step(after),
            "flag_held_after_teleport_steps": int(cleared[0]) if len(cleared) else int(len(after))}


def summarise(truth: dict, poses: dict, odometry: dict, status) -> tuple[dict, np.ndarray, np.ndarray]:
    """The demo's summary of one flight from the node's messages (keyed by image utime)."""
    utimes = truth["utime"].astype(np.int64)
    estimate = estimate_track(truth, poses)
    errors = position_errors(estimate, truth)
    vo = dead_reckoning(truth, odometry)
    vo_errors = position_errors(vo, truth)
    final = utimes[-1]
    summary = {
        "steps": len(utimes),
        "poses_received": len(poses),
        "final_error_m": float(errors[-1]),
        "final_yaw_error_deg": float(abs(math.degrees(wrap_angle(estimate[-1, 2] - truth["yaw"][-1])))),
        "converged_step": first_converged_step(errors),
        "converged_flag_at_end": bool(poses[int(final)].converged) if int(final) in poses else None,
        "vo_only_final_error_m": float(vo_errors[-1]),
        "mean_step_ms": float(status.mean_step_ms) if status is not None else None,
        "odometry_failures": int(status.odometry_failures) if status is not None else None,
        "distance_flown_m": float(np.hypot(np.diff(truth["x"]), np.diff(truth["y"])).sum()),
    }
    return summary, estimate, vo


def percentile(values, q: float) -> float | None:
    values = [v for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))]
    return float(np.percentile(values, q)) if values else None
