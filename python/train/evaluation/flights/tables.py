"""The flights experiment's summary as Markdown tables: the headline (:func:`markdown_table`),
per stage (:func:`stage_table`) and the converged flag (:func:`confidence_table`)."""
from __future__ import annotations

from .summary import PAPER


def fmt(value, digits=1, suffix=""):
    if value is None:
        return "–"
    return f"{value:.{digits}f}{suffix}"


def markdown_table(summary: dict) -> str:
    """The headline table: locked (below 95 m from some step to the end), its step, the RMSE
    after it and the loss of lock, then the paper's first-pass convergence and RMSE after it."""
    header = ("| area | variant | trajectories (mean km) | locked | locked within 200 steps | median lock step | "
              "median RMSE after lock (m) | median yaw RMSE after lock (°) | loss of lock (median) | "
              "paper's converged (first < 95 m) | paper's within 200 steps | paper's median RMSE (m) | "
              "VO alone: median final error (m) | embedding: truth's median rank | ms/step |")
    lines = [header, "|" + "---|" * 15]
    rows = list(summary["rows"]) + ([summary["overall"]] if summary["overall"] else [])
    for row in rows:
        name = f"**{row['area']}**" if row["area"] == "all areas" else row["area"]
        loss = row.get("median_loss_of_lock")
        lines.append(f"| {name} | {row['variant']} | {row['trajectories']} ({fmt(row['mean_length_km'])}) | "
                     f"{fmt(row.get('locked_percent'), 1, '%')} | {fmt(row.get('locked_within_200_percent'), 1, '%')} | "
                     f"{fmt(row.get('median_lock_step'), 0)} | {fmt(row.get('median_rmse_locked_m'))} | "
                     f"{fmt(row.get('median_yaw_rmse_locked_deg'))} | {fmt(loss * 100 if loss is not None else None, 1, '%')} | "
                     f"{fmt(row['converged_percent'], 1, '%')} | {fmt(row['within_200_percent'], 1, '%')} | "
                     f"{fmt(row['median_rmse_m'])} | {fmt(row['vo_median_final_error_m'], 0)} | "
                     f"{fmt(row['embedding_median_rank'] * 100 if row['embedding_median_rank'] is not None else None, 2, '%')} | "
                     f"{fmt(row['mean_step_ms'])} |")
    lines.append(f"| *paper 1 (§VI)* | 3 years (Bristol) | {PAPER['trajectories']} (≈ 4) | – | – | – | – | – | – | "
                 f"{PAPER['converged_percent']}% | {PAPER['within_200_percent']}% | {PAPER['rmse_m']} | – | – | "
                 f"{PAPER['step_ms']:g} (8-core i7) |")
    if summary["targets"]:
        lines += ["", "| target (issue 14), all base areas | bound | measured | met |", "|---|---|---|---|"]
        names = {"locked_percent": "locked", "locked_within_200_percent": "locked within 200 steps",
                 "median_rmse_locked_m": "median position RMSE after lock (m)",
                 "median_yaw_rmse_locked_deg": "median yaw RMSE after lock (°)"}
        for key, target in summary["targets"].items():
            bound = f"≥ {target['target']:g}%" if key.endswith("percent") else f"≤ {target['target']:g}"
            lines.append(f"| {names[key]} | {bound} | {fmt(target['value'])} | {'yes' if target['met'] else '**no**'} |")
    return "\n".join(lines) + "\n"


def stage_table(summary: dict) -> str:
    """Where it falls short, stage by stage."""
    lines = ["| area | variant | odometry failures | VO drift (median, % of distance) | embedding: truth in top 1% of grid entries | "
             "lost after convergence (median share of steps) | node's converged flag set at the end | flag set while > 95 m (median share) | median step of convergence |",
             "|" + "---|" * 9]
    for row in summary["rows"]:
        lines.append(f"| {row['area']} | {row['variant']} | {fmt(row['odometry_failure_percent'], 1, '%')} | "
                     f"{fmt(row['vo_median_drift_percent'], 1, '%')} | {fmt(row['embedding_top1_percent'], 1, '%')} | "
                     f"{fmt(row['median_lost_fraction'] * 100 if row['median_lost_fraction'] is not None else None, 1, '%')} | "
                     f"{fmt(row['node_flag_at_end_percent'], 0, '%')} | {fmt(row['flag_wrong_percent'], 1, '%')} | "
                     f"{fmt(row['median_converged_step'], 0)} |")
    diag = summary.get("diagnosis") or {}
    if diag.get("by_length"):
        lines += ["", "| base imagery, by length | trajectories | converged | within 200 steps |", "|---|---|---|---|"]
        for item in diag["by_length"]:
            lines.append(f"| {item['km'][0]:g}–{item['km'][1]:g} km | {item['trajectories']} | "
                         f"{fmt(item['converged_percent'], 1, '%')} | {fmt(item['within_200_percent'], 1, '%')} |")
        ranks = diag["embedding_median_rank"]
        lines += ["", "Embedding rank of the truth (median over trajectories of the per-trajectory median): "
                  f"converged {fmt(100 * ranks['converged'] if ranks['converged'] is not None else None, 2, '%')}, "
                  f"converged only after step 200 {fmt(100 * ranks['converged_after_200'] if ranks['converged_after_200'] is not None else None, 2, '%')}, "
                  f"never converged {fmt(100 * ranks['never_converged'] if ranks['never_converged'] is not None else None, 2, '%')} "
                  f"({len(diag['never_converged'])} trajectories)."]
        early, odometry = diag["embedding_top1_first200_median"], diag["odometry_failure_rate_mean"]
        if early["converged"] is not None and early["never_converged"] is not None:
            lines += ["", "Over the first 200 steps, the truth is within the top 1% of grid entries in "
                      f"{100 * early['converged']:.0f}% of the sampled frames (median) of the trajectories that converge "
                      f"and {100 * early['never_converged']:.0f}% of those that never do; odometry fails on "
                      f"{100 * odometry['converged']:.1f}% vs {100 * odometry['never_converged']:.1f}% of their frames."]
    return "\n".join(lines) + "\n"


def confidence_table(summary: dict) -> str:
    """The node's converged flag (pose_t.converged) against the truth, per row; kidnapped rows
    also before / after the jump, and their recovery."""
    lines = ["| area | variant | steps | flag set | false confidence: trajectories | false confidence: steps | "
             "flagged steps that are wrong | true confidence (flagged, of steps < 95 m) |", "|" + "---|" * 8]
    for row in summary["rows"] + ([summary["overall"]] if summary["overall"] else []):
        for segment, value in (row.get("confidence") or {}).items():
            label = row["variant"] if segment == "all" else f"{row['variant']}, {segment.replace('_', ' ')}"
            lines.append(f"| {row['area']} | {label} | {value['steps']} | {fmt(value['flagged_steps_percent'], 1, '%')} | "
                         f"{fmt(value['false_trajectories_percent'], 1, '%')} | {fmt(value['false_steps_percent'], 2, '%')} | "
                         f"{fmt(value['flagged_wrong_percent'], 1, '%')} | {fmt(value['true_confidence_percent'], 1, '%')} |")
    kidnapped = [row for row in summary["rows"] + ([summary["overall"]] if summary["overall"] else [])
                 if row.get("kidnapped")]
    if kidnapped:
        lines += ["", "| area | variant | kidnapped (mean jump) | steps after the jump (median) | tracking at the jump | "
                  "recovered | recovered, of those tracking | steps to recover: median [q25–q75] | "
                  "flag still set after the jump (median steps) |", "|" + "---|" * 9]
        for row in kidnapped:
            k = row["kidnapped"]
            q25, q50, q75 = k["recover_steps"]
            lines.append(f"| {row['area']} | {row['variant']} | {k['trajectories']} ({k['mean_jump_m']:.0f} m) | "
                         f"{fmt(k['median_steps_after_teleport'], 0)} | {fmt(k['tracking_at_teleport_percent'], 1, '%')} | "
                         f"{fmt(k['recovered_percent'], 1, '%')} | {fmt(k['recovered_of_tracking_percent'], 1, '%')} | "
                         + (f"{q50:.0f} [{q25:.0f}–{q75:.0f}]" if q50 is not None else "–")
                         + f" | {fmt(k['flag_held_after_teleport_steps_median'], 0)} |")
    sweep = summary.get("spread_sweep")
    if sweep:
        quart = sweep["spread_quartiles_m"]
        lines += ["", f"Particle spread (m, quartiles) on the steps below 95 m: "
                  f"{' / '.join(fmt(v, 0) for v in quart['below_95'] or [])}; at or above 95 m: "
                  f"{' / '.join(fmt(v, 0) for v in quart['above_95'] or [])} "
                  f"({sweep['trajectories']} trajectories, {sweep['steps']} steps). The filter's part of the flag "
                  "with other thresholds (cluster spread < T, cluster weight ≥ W and the likelihood monitor quiet; "
                  "the node's flag also waits for the monitor to settle and for its confidence check):", "",
                  "| T (m) | W | flag set | false confidence: trajectories | false confidence: steps | "
                  "flagged steps that are wrong | true confidence |", "|" + "---|" * 7]
        for segment, rows in {"": sweep["rows"], **sweep.get("segments", {})}.items():
            for r in rows:
                label = f"{r['threshold_m']}" + (f", {segment.replace('_', ' ')}" if segment else "")
                lines.append(f"| {label} | {r.get('min_weight', 0.0):g} | {fmt(r['flagged_steps_percent'], 1, '%')} | "
                             f"{fmt(r['false_trajectories_percent'], 1, '%')} | {fmt(r['false_steps_percent'], 2, '%')} | "
                             f"{fmt(r['flagged_wrong_percent'], 1, '%')} | {fmt(r['true_confidence_percent'], 1, '%')} |")
    return "\n".join(lines) + "\n"
