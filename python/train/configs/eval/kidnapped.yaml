# Kidnapped aircraft (issue 8): half way through every trajectory the true position jumps 2–3 km
# in a random direction inside the area (seeded: train.sim.simulate.Teleport); the camera frames follow
# the new position and nothing else tells the node (its odometry sees two unrelated frames).
# Metrics: share recovered (error back below 95 m and staying there to the end), steps to recover,
# and false confidence (pose_t.converged set while ≥ 95 m off) before and after the jump.
# 4–6 km so that about 500 steps follow the jump (global convergence takes ~160 steps).
#   python -m train.evaluate flights --config python/train/configs/eval/kidnapped.yaml --out out/eval/kidnapped
# Twin with recovery off: kidnapped_recovery_off.yaml.
name: kidnapped
seed: 6
length_km: [4.0, 6.0]
teleport: {at_fraction: 0.5, distance_m: [2000, 3000]}
embedding_every: 0           # no embedding diagnostic: this config is about the filter
areas:
  - spec: python/train/configs/areas/val_a.yaml
    trajectories: 20
  - spec: python/train/configs/areas/val_b.yaml
    trajectories: 20
