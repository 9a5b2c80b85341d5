"""The flights experiment's summary: per area and variant (:func:`group_summary`), the node's
converged flag against the truth (:func:`confidence_summary`, :func:`spread_sweep`), kidnapped
trajectories (:func:`kidnap_summary`), where the base imagery falls short (:func:`diagnosis`),
and the paper's numbers and issue 14's targets beside them (:func:`summarise_results`)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..metrics import CONVERGED_M, percentile, position_errors


PAPER = {"converged_percent": 78.2, "within_200_percent": 61.4, "rmse_m": "50–100 (typical)",
         "yaw_rmse_deg": "5–10 (typical)", "step_ms": 75.0, "trajectories": 500}
# Issue 14's targets, on the headline (locked) columns.
TARGETS = {"locked_percent": 90.0, "locked_within_200_percent": 80.0, "median_rmse_locked_m": 30.0,
           "median_yaw_rmse_locked_deg": 3.0}


def group_summary(results: list[dict]) -> dict:
    ok = [r for r in results if "error" not in r]
    n = len(ok)
    converged = [r for r in ok if r["converged_step"] is not None]
    pct = lambda k: 100.0 * k / n if n else None  # noqa: E731
    return {
        "trajectories": n,
        "failed_runs": len(results) - n,
        "mean_length_km": float(np.mean([r["distance_flown_m"] for r in ok]) / 1000) if n else None,
        "mean_steps": float(np.mean([r["steps"] for r in ok])) if n else None,
        "converged_percent": pct(len(converged)),
        "within_200_percent": pct(sum(r["converged_step"] < 200 for r in converged)),
        "stays_converged_percent": pct(sum(r["stays_converged_step"] is not None for r in ok)),
        # Headline (issue 14): locked = below 95 m from some step to the end; RMSE from that step.
        "locked_percent": pct(sum(r["stays_converged_step"] is not None for r in ok)),
        "locked_within_200_percent": pct(sum(r["stays_converged_step"] is not None and r["stays_converged_step"] < 200
                                             for r in ok)),
        "median_lock_step": percentile([r["stays_converged_step"] for r in ok], 50),
        "median_rmse_locked_m": percentile([r.get("rmse_stays_m") for r in ok], 50),
        "median_yaw_rmse_locked_deg": percentile([r.get("yaw_rmse_stays_deg") for r in ok], 50),
        "median_loss_of_lock": percentile([r.get("loss_of_lock_fraction") for r in ok], 50),
        "median_converged_step": percentile([r["converged_step"] for r in converged], 50),
        "median_rmse_m": percentile([r["rmse_m"] for r in converged], 50),
        "median_yaw_rmse_deg": percentile([r["yaw_rmse_deg"] for r in converged], 50),
        "median_rmse_stays_m": percentile([r.get("rmse_stays_m") for r in ok], 50),
        "median_yaw_rmse_stays_deg": percentile([r.get("yaw_rmse_stays_deg") for r in ok], 50),
        "yaw_rmse_below_45_percent": (100.0 * np.mean([r["yaw_rmse_deg"] < 45 for r in converged])
                                      if converged else None),
        "median_lost_fraction": percentile([r["lost_fraction_after_convergence"] for r in converged], 50),
        "mean_error_m": float(np.mean([r["mean_error_m"] for r in ok])) if n else None,
        "median_final_error_m": percentile([r["final_error_m"] for r in ok], 50),
        "vo_median_final_error_m": percentile([r["vo_final_error_m"] for r in ok], 50),
        "vo_median_drift_percent": percentile([r["vo_drift_percent"] for r in ok], 50),
        "vo_median_rmse_m": percentile([r["vo_rmse_m"] for r in ok], 50),
        "odometry_failure_percent": (100.0 * sum(r["odometry_failures"] or 0 for r in ok) / sum(r["steps"] for r in ok)
                                     if n else None),
        "embedding_median_rank": percentile([r["embedding_median_rank"] for r in ok], 50),
        "embedding_top1_percent": (100.0 * float(np.mean([r["embedding_top1_percent"] for r in ok
                                                          if r["embedding_top1_percent"] is not None]))
                                   if any(r.get("embedding_top1_percent") is not None for r in ok) else None),
        "node_flag_at_end_percent": pct(sum(bool(r.get("node_converged_flag_at_end")) for r in ok)),
        "flag_wrong_percent": (100.0 * percentile([r["flag_wrong_fraction"] for r in ok], 50)
                               if any(r.get("flag_wrong_fraction") is not None for r in ok) else None),
        "mean_step_ms": float(np.mean([r["mean_step_ms"] for r in ok if r["mean_step_ms"] is not None])) if n else None,
        "confidence": {segment: value for segment in ("all", "before_teleport", "after_teleport")
                       if (value := confidence_summary(ok, segment)) is not None},
        "kidnapped": kidnap_summary(ok),
    }


def confidence_summary(results: list[dict], segment: str = "all") -> dict | None:
    """The node's converged flag over a group (metrics.confidence_metrics per trajectory):
    false confidence = flagged while ≥ 95 m off, as a share of the trajectories where it happens
    at least once, of all steps and of the flagged steps; true confidence = the share of the
    steps below 95 m that are flagged."""
    parts = [r["confidence"][segment] for r in results if segment in (r.get("confidence") or {})]
    if not parts:
        return None
    total = {key: sum(part[key] for part in parts) for key in ("steps", "flagged", "false", "true", "below")}
    share = lambda a, b: 100.0 * a / b if b else None  # noqa: E731
    return {"trajectories": len(parts), "steps": total["steps"],
            "flagged_steps_percent": share(total["flagged"], total["steps"]),
            "false_trajectories_percent": share(sum(part["false"] > 0 for part in parts), len(parts)),
            "false_steps_percent": share(total["false"], total["steps"]),
            "flagged_wrong_percent": share(total["false"], total["flagged"]),
            "true_confidence_percent": share(total["true"], total["below"])}


def kidnap_summary(results: list[dict]) -> dict | None:
    """Kidnapped trajectories (metrics.recovery_metrics): the share that recovered (error back
    below 95 m from some step after the jump to the end), of all and of those that were tracking
    just before the jump, and the steps it took (median and quartiles over the recovered)."""
    kidnapped = [r for r in results if r.get("teleport_step") is not None]
    if not kidnapped:
        return None
    tracking = [r for r in kidnapped if r["tracking_at_teleport"]]
    steps = [r["recover_steps"] for r in kidnapped if r["recovered"]]
    share = lambda items: 100.0 * np.mean([r["recovered"] for r in items]) if items else None  # noqa: E731
    return {"trajectories": len(kidnapped),
            "mean_jump_m": float(np.mean([r["teleport_m"] for r in kidnapped])),
            "median_steps_after_teleport": percentile([r["steps_after_teleport"] for r in kidnapped], 50),
            "tracking_at_teleport_percent": 100.0 * len(tracking) / len(kidnapped),
            "recovered_percent": share(kidnapped), "recovered_of_tracking_percent": share(tracking),
            "recover_steps": [percentile(steps, q) for q in (25, 50, 75)],
            "flag_held_after_teleport_steps_median": percentile(
                [r["flag_held_after_teleport_steps"] for r in tracking], 50)}


SPREAD_THRESHOLDS_M = (20, 30, 40, 60, 80, 100)
CLUSTER_WEIGHTS = (0.0, 0.5, 0.7, 0.9)  # with pose_t.cluster_weight (issue 14); 0: the spread alone


def spread_sweep(jobs: list[dict]) -> dict | None:
    """What the filter's part of the flag would say with other thresholds, from the per-step
    spread (the heaviest cluster's, pose_t.covariance), cluster weight (pose_t.cluster_weight,
    where recorded) and likelihood monitor of the finished trajectories: flag = spread < T,
    weight ≥ W and lost_probability = 0 (particle_filter.cpp's rule without the monitor's settling
    and the localiser's confidence check, which only clear it further): false and true confidence
    per (T, W) over all their steps (and, for kidnapped trajectories, before and from the jump),
    and the spread's quartiles on the steps below and above 95 m."""
    errors, spreads, weights, lost, owners, after = [], [], [], [], [], []
    for k, job in enumerate(jobs):
        npz = Path(job["result"]).with_suffix(".npz")
        if not npz.is_file():
            continue
        tracks = np.load(npz)
        if "lost_probability" not in tracks:
            continue
        truth = {"x": tracks["truth"][:, 0], "y": tracks["truth"][:, 1]}
        errors.append(position_errors(tracks["estimate"], truth))
        spreads.append(tracks["spread"])
        weights.append(tracks["cluster_weight"] if "cluster_weight" in tracks else np.ones(len(tracks["spread"])))
        lost.append(tracks["lost_probability"] > 0)
        owners.append(np.full(len(tracks["spread"]), k))
        jump = json.loads(Path(job["result"]).read_text()).get("teleport_step")
        after.append(np.arange(len(tracks["spread"])) >= (jump if jump is not None else len(tracks["spread"])))
    if not errors:
        return None
    errors, spreads, weights = np.concatenate(errors), np.concatenate(spreads), np.concatenate(weights)
    lost, owners, after = np.concatenate(lost), np.concatenate(owners), np.concatenate(after)
    below = errors < CONVERGED_M

    def rows_for(window: np.ndarray) -> list[dict]:
        rows = []
        for threshold, weight in [(t, w) for w in CLUSTER_WEIGHTS for t in SPREAD_THRESHOLDS_M]:
            flag = (spreads < threshold) & (weights >= weight) & ~lost & window
            false = flag & ~below
            rows.append({"threshold_m": threshold, "min_weight": weight,
                         "flagged_steps_percent": 100.0 * flag.sum() / window.sum(),
                         "false_steps_percent": 100.0 * false.sum() / window.sum(),
                         "false_trajectories_percent": (100.0 * len(np.unique(owners[false]))
                                                        / len(np.unique(owners[window]))),
                         "flagged_wrong_percent": 100.0 * false.sum() / flag.sum() if flag.any() else None,
                         "true_confidence_percent": (100.0 * (flag & below).sum() / (below & window).sum()
                                                     if (below & window).any() else None)})
        return rows

    quartiles = lambda values: [float(v) for v in np.nanpercentile(values, [25, 50, 75])] if len(values) else None  # noqa: E731
    segments = {"before_teleport": rows_for(~after), "after_teleport": rows_for(after)} if after.any() else {}
    return {"trajectories": int(len(np.unique(owners))), "steps": int(len(errors)),
            "rows": rows_for(np.ones(len(errors), bool)), "segments": segments,
            "spread_quartiles_m": {"below_95": quartiles(spreads[below]), "above_95": quartiles(spreads[~below])}}


def summarise_results(config: dict, jobs: list[dict]) -> dict:
    results = {}
    for job in jobs:
        path = Path(job["result"])
        if path.is_file():
            results[job["id"]] = json.loads(path.read_text())
    groups: dict[tuple[str, str], list[dict]] = {}
    for job in jobs:
        if job["id"] in results:
            groups.setdefault((job["area"], job["variant"]), []).append(results[job["id"]])
    rows = []
    for (area, variant), items in groups.items():
        if variant == "none":
            rows.append({"area": area, "variant": variant, **group_summary(items)})
    # The variants fly the first N base trajectories: the base row restricted to those is their baseline.
    for (area, variant), items in groups.items():
        if variant == "none":
            continue
        if not any(r["area"] == area and r["variant"].startswith("none (first") for r in rows):
            count = max(len(v) for (a, name), v in groups.items() if a == area and name != "none")
            paired = [r for r in groups.get((area, "none"), []) if r.get("index", 0) < count]
            if paired:
                rows.append({"area": area, "variant": f"none (first {count})", **group_summary(paired)})
        rows.append({"area": area, "variant": variant, **group_summary(items)})
    base = [r for (area, variant), items in groups.items() if variant == "none" for r in items]
    # The embedding where convergence is decided: the truth's rank over the first 200 steps.
    for job in jobs:
        result = results.get(job["id"])
        npz = Path(job["result"]).with_suffix(".npz")
        if result is not None and job["variant"] == "none" and "error" not in result and npz.is_file():
            tracks = np.load(npz)
            early = tracks["embedding_rank"][tracks["embedding_steps"] < 200]
            result["embedding_top1_first200"] = float(np.mean(early < 0.01)) if len(early) else None
            result["odometry_failure_rate"] = result["odometry_failures"] / result["steps"] if result["steps"] else None
    overall = {"area": "all areas", "variant": "none", **group_summary(base)} if base else None
    targets = {}
    if overall and overall["trajectories"]:
        for key, bound in TARGETS.items():
            value = overall[key]
            ok = value is not None and (value >= bound if key.endswith("percent") else value <= bound)
            targets[key] = {"target": bound, "value": value, "met": bool(ok)}
    return {"config": config["name"], "planned": len(jobs), "done": len(results), "rows": rows, "overall": overall,
            "targets": targets, "paper": PAPER, "diagnosis": diagnosis(base),
            "spread_sweep": spread_sweep([job for job in jobs if job["id"] in results])}


LENGTH_BINS_KM = (1.0, 2.5, 4.0, 5.5, 7.0)


def diagnosis(base: list[dict]) -> dict:
    """Where the base-imagery trajectories fall short: convergence by trajectory length (a short
    flight has fewer steps to converge in) and the embedding's rank for the trajectories that
    converged and those that did not."""
    ok = [r for r in base if "error" not in r]
    by_length = []
    for lo, hi in zip(LENGTH_BINS_KM[:-1], LENGTH_BINS_KM[1:]):
        items = [r for r in ok if lo * 1000 <= r["distance_flown_m"] < hi * 1000 + 1]
        if items:
            by_length.append({"km": [lo, hi], "trajectories": len(items),
                              "converged_percent": 100.0 * np.mean([r["converged_step"] is not None for r in items]),
                              "within_200_percent": 100.0 * np.mean([r["converged_step"] is not None and r["converged_step"] < 200
                                                                     for r in items])})
    converged = [r for r in ok if r["converged_step"] is not None]
    never = [r for r in ok if r["converged_step"] is None]
    late = [r for r in converged if r["converged_step"] >= 200]
    def share(items, key):
        return percentile([r.get(key) for r in items], 50)

    return {"by_length": by_length,
            "embedding_top1_first200_median": {"converged": share(converged, "embedding_top1_first200"),
                                               "never_converged": share(never, "embedding_top1_first200")},
            "odometry_failure_rate_mean": {
                "converged": float(np.mean([r.get("odometry_failure_rate") or 0 for r in converged])) if converged else None,
                "never_converged": float(np.mean([r.get("odometry_failure_rate") or 0 for r in never])) if never else None},
            "embedding_median_rank": {"converged": percentile([r["embedding_median_rank"] for r in converged], 50),
                                      "converged_after_200": percentile([r["embedding_median_rank"] for r in late], 50),
                                      "never_converged": percentile([r["embedding_median_rank"] for r in never], 50)},
            "never_converged": [{"id": r.get("id"), "km": round(r["distance_flown_m"] / 1000, 2), "steps": r["steps"],
                                 "embedding_median_rank": r["embedding_median_rank"],
                                 "odometry_failures": r["odometry_failures"]} for r in never]}
