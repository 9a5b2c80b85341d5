# Ablation (grid stage): a 50 m × 8-orientation int8 grid (train.grid's defaults before the
# accuracy study, docs/grid_accuracy.md) instead of the 80 m × 16 default, on the first 20
# trajectories of areas A and B of paper.yaml (same seeds).
#   python -m train.evaluate flights --config python/train/configs/eval/ablation_grid50.yaml --out out/eval/grid50
name: grid50
seed: 6
grid_args: {spacing: 50, orientations: 8}
areas:
  - spec: python/train/configs/areas/val_a.yaml
    trajectories: 20
  - spec: python/train/configs/areas/val_b.yaml
    trajectories: 20
