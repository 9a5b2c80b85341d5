"""How the particle cloud finds the truth (issue 18, the first steps from a prior): flights of an
evaluation config replayed through aerloc_node with the particle cloud published, and per step the
share of the cloud within 95 m and 30° of the true pose beside the estimate's error. Evidence that
is slow to arrive shows as a share that climbs slowly; a filter that holds a wrong hypothesis while
the truth's share is already large shows as a large share under a large error.

    PYTHONPATH=python .venv/bin/python bench/truth_share.py CONFIG EVAL_OUT VARIANT FLIGHTS OUT_DIR [NODE_ARGS...]

EVAL_OUT is a finished `train.evaluate flights` run of CONFIG (its models, node and grids are
reused; the flights are the same seeds); VARIANT is one of its variants ("none": the base imagery).
Writes OUT_DIR/truth_share.json and prints the share's quartiles over the flights at chosen steps.
Results: docs/results/large_area/README.md."""
import json
import sys
import tempfile
from pathlib import Path

import lcm
import numpy as np

from train.core.geometry import wrap_angle
from train.evaluation.flights import worker
from train.evaluation.flights.config import load_eval_config
from train.evaluation.flights.plan import prepare
from train.evaluation.metrics import CONVERGED_M
from train.runtime.messages import aerloc

STEPS = (0, 10, 20, 30, 40, 50, 75, 100)
NEAR_YAW = np.radians(30.0)

config_path, eval_out, variant, flights, out = Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3], int(sys.argv[4]), Path(sys.argv[5])
node_args = ["--particles-channel", "AERLOC_PARTICLES", "--particles-max", "2000", *sys.argv[6:]]
out.mkdir(parents=True, exist_ok=True)
jobs = [job for job in prepare(load_eval_config(config_path), eval_out, log=lambda *a: None) if job["variant"] == variant]
if len(jobs) < flights:
    sys.exit(f"truth_share: error: {eval_out} plans {len(jobs)} flights of variant {variant!r}, not {flights}")

flights_out = []
with tempfile.TemporaryDirectory(prefix="truth_share_") as work:
    for job in jobs[:flights]:
        log = Path(work) / f"{job['id']}.lcmlog"
        result = worker.run_trajectory({**job, "node_args": job["node_args"] + node_args, "output_log": str(log),
                                        "result": str(Path(work) / f"{job['id']}.json")})
        if "error" in result:
            sys.exit(f"truth_share: error: {job['id']}: {result['error']}")
        tracks = np.load(Path(work) / f"{job['id']}.npz")
        truth, estimate = tracks["truth"], tracks["estimate"]
        clouds = {message.utime: message for message in (aerloc.particles_t.decode(e.data)
                                                          for e in lcm.EventLog(str(log), "r") if e.channel == "AERLOC_PARTICLES")}
        share = []
        for step, utime in enumerate(worker.step_utimes(len(truth))):
            cloud = clouds[utime]
            distance = np.hypot(np.array(cloud.x) - truth[step, 0], np.array(cloud.y) - truth[step, 1])
            turn = np.abs(wrap_angle(np.array(cloud.yaw) - truth[step, 2]))
            share.append(round(float(np.mean((distance < CONVERGED_M) & (turn < NEAR_YAW))), 3))
        error = np.hypot(estimate[:, 0] - truth[:, 0], estimate[:, 1] - truth[:, 1])
        flights_out.append({"id": job["id"], "lock_step": result.get("stays_converged_step"), "truth_share": share,
                            "error_m": [round(float(e), 1) for e in error]})
        print(job["id"], "lock step", result.get("stays_converged_step"),
              "truth share", " ".join(f"{s}:{share[s]:.2f}" for s in STEPS if s < len(share)), flush=True)

print(f"\n{len(flights_out)} flights, {variant}: the truth's share of the cloud (within {CONVERGED_M:.0f} m and 30°), "
      "quartiles; flights whose estimate is below 95 m")
print("| step | 25% | median | 75% | estimate < 95 m |\n|---:|---:|---:|---:|---:|")
for step in STEPS:
    values = [f["truth_share"][step] for f in flights_out if step < len(f["truth_share"])]
    near = [f["error_m"][step] < CONVERGED_M for f in flights_out if step < len(f["error_m"])]
    q = np.percentile(values, [25, 50, 75])
    print(f"| {step} | {q[0]:.2f} | {q[1]:.2f} | {q[2]:.2f} | {100 * np.mean(near):.0f}% |")
(out / "truth_share.json").write_text(json.dumps({"config": str(config_path), "variant": variant,
                                                  "node_args": sys.argv[6:], "flights": flights_out}) + "\n")
