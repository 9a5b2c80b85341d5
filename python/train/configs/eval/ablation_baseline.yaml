# Reference for the ablations: paper.yaml's settings on the first 20 trajectories of areas A and
# B (same seeds), run with the same node build as the ablations.
#   python -m train.evaluate flights --config python/train/configs/eval/ablation_baseline.yaml --out out/eval/baseline20
name: baseline20
seed: 6
areas:
  - spec: python/train/configs/areas/val_a.yaml
    trajectories: 20
  - spec: python/train/configs/areas/val_b.yaml
    trajectories: 20
