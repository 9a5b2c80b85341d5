"""Where the node's flagged estimate ranks in the frame's own retrieval (a global consistency
test for the converged flag, measured offline; docs/reliability.md, end of §1).

For the flagged steps of finished flights of an evaluation run, the flight's frames are rendered
again as the harness renders them (same seed, area and camera; nadir cameras only), each frame is
cut and described as the node does (train.evaluation.flights.worker.frame_descriptors),
and the estimate's interpolated grid descriptor is ranked among every grid entry (nodes ×
orientations): rank = share of entries nearer to the frame's descriptor than the estimate's.
A true lock ranks near the top; a look-alike the filter holds for other reasons need not.

    PYTHONPATH=python .venv/bin/python bench/estimate_rank.py RUN_DIR AREA_DIR GRID OUT.json [--every N] [--flights ID,...]

RUN_DIR: a `train.evaluate flights` output (its trajectories/*.json and .npz); AREA_DIR: the
cached area the flights flew (out/eval/cache/areas/NAME); GRID: the grid the node used."""
import argparse
import json
from pathlib import Path

import numpy as np

from train.evaluation.flights.worker import frame_descriptors, grid_rank
from train.grid.format import read_grid
from train.sim.area import load_area
from train.sim.simulate import FlightParameters, render_camera, simulate_flight

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("run", type=Path)
parser.add_argument("area", type=Path)
parser.add_argument("grid", type=Path)
parser.add_argument("out", type=Path)
parser.add_argument("--every", type=int, default=10, help="every Nth flagged step of a flight")
parser.add_argument("--flights", default="", help="comma-separated trajectory ids (default: all)")
parser.add_argument("--model", default="models/image.onnx")
parser.add_argument("--max-steps", type=int, default=3000, help="the run config's max_steps")
args = parser.parse_args()

area = load_area(args.area)
raster = area.raster("aerial")
grid = read_grid(args.grid)
grid_flat = grid.descriptors.reshape(-1, grid.dim).astype(np.float32)
wanted = set(filter(None, args.flights.split(",")))
rows = []
for path in sorted((args.run / "trajectories").glob("*.json")):
    job = json.loads(path.read_text())
    if (wanted and job["id"] not in wanted) or job["camera"].get("model") == "pinhole" or job.get("teleport"):
        continue
    track = np.load(path.with_suffix(".npz"))
    flagged = np.flatnonzero(track["node_converged"])[::args.every]
    if len(flagged) == 0:
        continue
    flight = simulate_flight(area, args.max_steps, np.random.default_rng(job["seed"]), FlightParameters(),
                             distance_m=job["length_m"])
    assert np.allclose(flight.x[:len(track["truth"])], track["truth"][:, 0]), f"{job['id']}: another flight"
    frames = render_camera(area, flight, job["camera"]["footprint_m"], job["camera"]["image_px"], raster=raster)
    mpp = job["camera"]["footprint_m"] * flight.scale / job["camera"]["image_px"]
    descriptors = frame_descriptors(frames, flagged, mpp, grid, args.model)
    errors = np.hypot(*(track["estimate"][:, :2] - track["truth"][:, :2]).T)
    for descriptor, step in zip(descriptors, flagged):
        at_estimate = grid.interpolate(*track["estimate"][step])
        if at_estimate is None:
            continue
        distance = float(np.linalg.norm(descriptor - at_estimate))
        rows.append({"id": job["id"], "step": int(step), "error_m": float(errors[step]),
                     "rank": grid_rank(descriptor, grid_flat, distance),
                     "distance": distance})
    print(job["id"], len(flagged), "flagged steps ranked", flush=True)

true_ranks = np.array([r["rank"] for r in rows if r["error_m"] < 95])
false_ranks = np.array([r["rank"] for r in rows if r["error_m"] >= 95])
summary = {name: {"steps": len(r), **({f"p{q}": float(np.percentile(r, q)) for q in (5, 25, 50, 75, 95, 99)}
                                      if len(r) else {})}
           for name, r in (("within_95m", true_ranks), ("at_least_95m", false_ranks))}
args.out.write_text(json.dumps({"run": str(args.run), "grid": str(args.grid), "summary": summary, "steps": rows},
                               indent=1) + "\n")
print(json.dumps(summary, indent=1))
