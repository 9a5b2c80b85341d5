# Ablation (filter stage): the node's lost-aircraft recovery (augmented MCL, uniform particle
# injection; on by default since commit 437f0f9) switched off, on the first 20 trajectories of
# areas A and B of paper.yaml (same seeds). Compare with ablation_baseline.yaml (same node build).
#   python -m train.evaluate flights --config python/train/configs/eval/ablation_recovery_off.yaml --out out/eval/recovery_off
name: recovery_off
seed: 6
node_args: [--recovery, "off"]
areas:
  - spec: python/train/configs/areas/val_a.yaml
    trajectories: 20
  - spec: python/train/configs/areas/val_b.yaml
    trajectories: 20
