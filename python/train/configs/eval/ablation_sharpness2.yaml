# Ablation (filter stage): the measurement likelihood sharpened, P(z|x)^2 instead of the paper's
# (64 − z)/64, on the first 20 trajectories of areas A and B of paper.yaml (same seeds).
#   python -m train.evaluate flights --config python/train/configs/eval/ablation_sharpness2.yaml --out out/eval/sharpness2
name: sharpness2
seed: 6
node_args: [--sharpness, "2"]
areas:
  - spec: python/train/configs/areas/val_a.yaml
    trajectories: 20
  - spec: python/train/configs/areas/val_b.yaml
    trajectories: 20
