# Motion-noise ablation (issue 14, item 1): sigma_xy x sigma_yaw of the fixed-noise motion model on
# the three evaluation areas, a few short trajectories per area (same seeds in every cell), run
# one cell per --node-args:
#   python -m train.evaluate flights --config python/train/configs/eval/motion_noise.yaml \
#       --out out/eval/noise_xy3.2_yaw2 --workers 1 --node-args "--sigma-xy 3.2 --sigma-yaw 2"
# Results: docs/results/motion_noise.md.
name: motion_noise
seed: 6
length_km: [2.0, 3.0]        # ≈ 500 steps: convergence (~160 steps) and some tracking after it
embedding_every: 0           # no embedding diagnostic: this config is about the filter
areas:
  - spec: python/train/configs/areas/val_a.yaml
    trajectories: 4
  - spec: python/train/configs/areas/val_b.yaml
    trajectories: 4
  - spec: python/train/configs/areas/val_c.yaml
    trajectories: 4
