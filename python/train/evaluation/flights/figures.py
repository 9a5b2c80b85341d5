"""The flights experiment's figures (paper 1, Fig. 5): example trajectories and their errors per
area, convergence and RMSE distributions (:func:`plot_figures`), and one frame under every
appearance variant (:func:`plot_variant_examples`). matplotlib is imported where a figure is
drawn: only the report needs it."""
from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
from PIL import Image

from ...core.atomic import atomic_path
from ...sim.appearance import apply_variant
from ...sim.area import load_area
from ..metrics import CONVERGED_M, position_errors, yaw_errors_deg
from .config import variant_operations
from .summary import summarise_results


def save_png(figure, path: Path) -> None:
    """Atomically, as a 256-colour PNG (the figures go into the repository: keep them small)."""
    buffer = io.BytesIO()
    figure.savefig(buffer, dpi=80, format="png")
    image = Image.open(buffer).convert("RGB").quantize(256, method=Image.Quantize.MEDIANCUT)
    with atomic_path(path) as tmp:
        image.save(tmp, format="PNG", optimize=True)


def plot_figures(config: dict, jobs: list[dict], out: Path) -> list[Path]:
    """The paper's Fig. 5: example trajectories over the map and their errors in time per area;
    convergence histogram; RMSE distributions; and the appearance variants side by side."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    results = {job["id"]: json.loads(Path(job["result"]).read_text()) for job in jobs if Path(job["result"]).is_file()}
    results = {k: v for k, v in results.items() if "error" not in v}
    written = []
    for area_config in config["areas"]:
        name = area_config["name"]
        base = [job for job in jobs if job["area"] == name and job["variant"] == "none" and job["id"] in results]
        if not base:
            continue
        area = load_area(base[0]["area_dir"])
        examples = base[:config["examples"]]
        figure, axes = plt.subplots(1, 3, figsize=(17, 5.2), gridspec_kw={"width_ratios": [1.15, 1, 1]})
        width_m, height_m = area.size_m
        t = area.transform
        axes[0].imshow(area.map[::12, ::12], extent=(0, width_m, -height_m, 0))
        colours = plt.cm.tab10(np.arange(len(examples)))
        for job, colour in zip(examples, colours):
            tracks = np.load(Path(job["result"]).with_suffix(".npz"))
            truth, estimate, vo = tracks["truth"], tracks["estimate"], tracks["vo"]
            axes[0].plot(truth[:, 0] - t.x0, truth[:, 1] - t.y0, "-", color="k", lw=1.2)
            axes[0].plot(vo[:, 0] - t.x0, vo[:, 1] - t.y0, ":", color=colour, lw=1.0)
            axes[0].plot(estimate[:, 0] - t.x0, estimate[:, 1] - t.y0, "-", color=colour, lw=1.0)
            steps = np.arange(len(truth))
            truth_d = {"x": truth[:, 0], "y": truth[:, 1], "yaw": truth[:, 2]}
            axes[1].plot(steps, position_errors(estimate, truth_d), color=colour, lw=0.9)
            axes[1].plot(steps, position_errors(vo, truth_d), ":", color=colour, lw=0.8)
            axes[2].plot(steps, yaw_errors_deg(estimate, truth_d), color=colour, lw=0.9)
        axes[0].plot([], [], "k-", label="ground truth (GT)")
        axes[0].plot([], [], "C0:", label="visual odometry alone (VO)")
        axes[0].plot([], [], "C0-", label="VO + embeddings (aerloc)")
        axes[0].set(xlim=(0, width_m), ylim=(-height_m, 0), xlabel="east (m)", ylabel="north (m)",
                    title=f"{name}: {len(examples)} example trajectories")
        axes[0].legend(loc="lower right", fontsize=7)
        axes[1].axhline(CONVERGED_M, color="grey", ls="--", lw=0.8)
        axes[1].set(yscale="log", ylim=(1, None), xlabel="step (1 s)", ylabel="localisation error (m)",
                    title="error (solid: aerloc, dotted: VO alone)")
        axes[2].set(xlabel="step (1 s)", ylabel="yaw error (°)", ylim=(0, 180), title="yaw error (aerloc)")
        figure.tight_layout()
        path = out / f"fig5_{name}.png"
        save_png(figure, path)
        plt.close(figure)
        written.append(path)

    # Convergence histogram (Fig. 5g), RMSE distributions (Fig. 5h, 5i) and mean error in time, by area.
    figure, axes = plt.subplots(1, 4, figsize=(19, 4.4))
    bins = np.arange(0, 1050, 50)
    for k, area_config in enumerate(config["areas"]):
        name = area_config["name"]
        items = [results[job["id"]] for job in jobs if job["area"] == name and job["variant"] == "none" and job["id"] in results]
        if not items:
            continue
        steps = [r["converged_step"] for r in items if r["converged_step"] is not None]
        label = f"{name} ({len(steps)}/{len(items)})"
        # Values past the last bin are counted in it (so every trajectory shows).
        axes[0].hist(np.clip(steps, 0, bins[-1] - 1), bins=bins, histtype="step", lw=1.5, label=label, color=f"C{k}")
        rmse = [r["rmse_m"] for r in items if r["rmse_m"] is not None]
        rmse_bins = np.arange(0, 1025, 25)
        axes[1].hist(np.clip(rmse, 0, rmse_bins[-1] - 1), bins=rmse_bins, histtype="step", lw=1.5, label=name,
                     color=f"C{k}")
        yaw = [r["yaw_rmse_deg"] for r in items if r["yaw_rmse_deg"] is not None]
        yaw_bins = np.arange(0, 93, 3)
        axes[2].hist(np.clip(yaw, 0, yaw_bins[-1] - 1), bins=yaw_bins, histtype="step", lw=1.5, label=name, color=f"C{k}")
        curves = []
        for job in jobs:
            if job["area"] == name and job["variant"] == "none" and job["id"] in results:
                tracks = np.load(Path(job["result"]).with_suffix(".npz"))
                truth = {"x": tracks["truth"][:, 0], "y": tracks["truth"][:, 1]}
                curves.append(position_errors(tracks["estimate"], truth))
        longest = max(len(c) for c in curves)
        padded = np.full((len(curves), longest), np.nan)
        for i, c in enumerate(curves):
            padded[i, :len(c)] = c
        counts = np.sum(~np.isnan(padded), 0)
        mean = np.nanmean(padded[:, counts >= 10], 0)
        median = np.nanmedian(padded[:, counts >= 10], 0)
        axes[3].plot(np.arange(len(mean)), mean, color=f"C{k}", label=f"{name} mean")
        axes[3].plot(np.arange(len(median)), median, "--", color=f"C{k}", lw=1, label=f"{name} median")
    axes[0].axvline(200, color="grey", ls="--", lw=0.8)
    axes[0].set(xlabel="step of convergence (error < 95 m)", ylabel="trajectories", title="convergence (Fig. 5g; last bin: ≥ 1000)")
    axes[1].set(xlabel="position RMSE after convergence (m)", ylabel="trajectories", title="position RMSE (Fig. 5h; last bin: ≥ 1000 m)")
    axes[2].set(xlabel="yaw RMSE after convergence (°)", ylabel="trajectories", title="yaw RMSE (Fig. 5i; last bin: ≥ 90°)")
    axes[3].axhline(CONVERGED_M, color="grey", ls="--", lw=0.8)
    axes[3].set(yscale="log", xlabel="step (1 s)", ylabel="localisation error (m)",
                title="mean / median error per step (≥ 10 trajectories)")
    for ax in axes:
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    figure.tight_layout()
    path = out / "convergence_rmse.png"
    save_png(figure, path)
    plt.close(figure)
    written.append(path)

    # Appearance variants: the same trajectories under each variant.
    summary = summarise_results(config, jobs)
    variant_rows = [row for row in summary["rows"] if row["variant"] != "none"]
    if variant_rows:
        figure, axes = plt.subplots(1, 3, figsize=(16, 4.2))
        labels = [f"{r['variant']}\n({r['trajectories']})" for r in variant_rows]
        x = np.arange(len(variant_rows))
        axes[0].bar(x - 0.2, [r["converged_percent"] or 0 for r in variant_rows], 0.4, label="converged")
        axes[0].bar(x + 0.2, [r["within_200_percent"] or 0 for r in variant_rows], 0.4, label="within 200 steps")
        axes[0].set(ylabel="% of trajectories", ylim=(0, 100), title=f"{variant_rows[0]['area']}: appearance variants")
        axes[1].bar(x, [100 * (r["embedding_top1_percent"] or 0) / 100 for r in variant_rows], color="C2")
        axes[1].set(ylabel="% of sampled frames", title="embedding: truth within the top 1% of grid entries")
        axes[2].bar(x - 0.2, [r["median_rmse_m"] or 0 for r in variant_rows], 0.4, label="position RMSE (m)", color="C3")
        axes[2].bar(x + 0.2, [r["median_yaw_rmse_deg"] or 0 for r in variant_rows], 0.4, label="yaw RMSE (°)", color="C4")
        axes[2].set(title="median RMSE after convergence")
        for ax in axes:
            ax.set_xticks(x, labels, fontsize=8)
            ax.grid(alpha=0.3, axis="y")
        axes[0].legend(fontsize=7)
        axes[2].legend(fontsize=7)
        figure.tight_layout()
        path = out / "variants.png"
        save_png(figure, path)
        plt.close(figure)
        written.append(path)
    return written


def plot_variant_examples(config: dict, jobs: list[dict], out: Path) -> Path | None:
    """One camera frame of the first variant trajectory under every variant (what the node sees)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    for area_config in config["areas"]:
        if not area_config["variants"]:
            continue
        area_dir = next(job["area_dir"] for job in jobs if job["area"] == area_config["name"])
        area = load_area(area_dir)
        height, width = area.aerial.shape[:2]
        window = np.s_[height // 2 - 300:height // 2 + 300, width // 2 - 300:width // 2 + 300]  # one tile's worth
        names = ["none", *area_config["variants"]]
        figure, axes = plt.subplots(1, len(names) + 1, figsize=(2.2 * (len(names) + 1), 2.6))
        for ax, name in zip(axes, names):
            operations = "none" if name == "none" else variant_operations(name, area_config["variants"][name])
            crop = apply_variant(area.aerial[window].copy(), operations, area.transform.gsd)
            ax.imshow(crop[::2, ::2])
            ax.set_title(name, fontsize=9)
            ax.axis("off")
        axes[-1].imshow(area.map[window][::2, ::2])
        axes[-1].set_title("map", fontsize=9)
        axes[-1].axis("off")
        figure.tight_layout()
        path = out / "variant_examples.png"
        save_png(figure, path)
        plt.close(figure)
        return path
    return None
