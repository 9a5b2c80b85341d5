"""The demo flights at many seeds (issue 14): each flight of `make demo` (train.simulate over the
demo area, 200 steps) replayed through aerloc_node offline, its final error against the visual
odometry alone integrated from the true start.

    PYTHONPATH=python .venv/bin/python bench/demo_seeds.py SEEDS OUT_DIR [--grid GRID] [--model IMAGE_ONNX] [NODE_ARGS...]

Offline, every frame is processed, as `make demo --node-args --process-all` would; the frames are
the demo's (same simulator, area and seed). Needs build/. Results: docs/evaluation.md."""
import json
import subprocess
import sys
from pathlib import Path

from train.evaluation.flights.worker import read_node_log
from train.evaluation.metrics import summarise
from train.sim.simulate import read_truth

root = Path(__file__).resolve().parents[1]


def shown(path: Path) -> str:
    """``path`` as the summary records it: relative to the repository where it lies inside."""
    return str(path.relative_to(root) if path.is_relative_to(root) else path)


seeds, out, node_args = int(sys.argv[1]), Path(sys.argv[2]), sys.argv[3:]
# Another grid of the demo area (a finer lattice) or image model (a study's models directory):
# --grid GRID and --model IMAGE_ONNX before the node's own arguments.
files = {"--grid": root / "demo/grid.bin", "--model": root / "models/image.onnx"}
while node_args[:1] and node_args[0] in files and len(node_args) > 1:
    files[node_args[0]], node_args = Path(node_args[1]).resolve(), node_args[2:]
grid, image_model = files["--grid"], files["--model"]
out.mkdir(parents=True, exist_ok=True)
rows = []
for seed in range(seeds):
    truth_path, log_in, log_out = out / f"truth_{seed}.csv", out / f"in_{seed}.lcmlog", out / f"out_{seed}.lcmlog"
    if not log_in.exists():
        subprocess.run([sys.executable, "-m", "train.simulate", "--area", str(root / "demo"), "--steps", "200",
                        "--seed", str(seed), "--truth", str(truth_path), "--log-out", str(log_in)], check=True, cwd=root)
    subprocess.run([str(root / "build/aerloc_node"), "--grid", str(grid),
                    "--model", str(image_model), "--seed", str(seed), "--log-in", str(log_in),
                    "--log-out", str(log_out), *node_args], check=True, capture_output=True)
    messages = read_node_log(log_out)
    status = messages["AERLOC_STATUS"]
    summary, _, _ = summarise(read_truth(truth_path), messages["AERLOC_POSE"], messages["AERLOC_ODOMETRY"],
                              status[max(status)] if status else None)
    row = {"seed": seed, "final_error_m": summary["final_error_m"], "vo_final_error_m": summary["vo_only_final_error_m"],
           "below_95_from_step": summary["converged_step"]}
    rows.append(row)
    print(seed, f"final {row['final_error_m']:.1f} m, odometry alone {row['vo_final_error_m']:.1f} m,",
          f"below 95 m from step {row['below_95_from_step']}", flush=True)
no_worse = sum(r["final_error_m"] <= r["vo_final_error_m"] for r in rows)
print(f"{seeds} seeds: final error no worse than odometry alone on {no_worse}/{seeds} ({no_worse / seeds:.0%});"
      f" below 95 m by step 200 on {sum(r['below_95_from_step'] is not None for r in rows)}/{seeds}")
(out / "summary.json").write_text(json.dumps({"grid": shown(grid), "model": shown(image_model), "node_args": node_args,
                                              "flights": rows}, indent=1) + "\n")
