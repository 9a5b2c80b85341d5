# Appearance variants at about half the strength of paper.yaml's (train.sim.appearance.VARIANTS), on the
# first 10 trajectories of area A (same seeds): how fast does each change degrade localisation?
#   python -m train.evaluate flights --config python/train/configs/eval/variants_mild.yaml --out out/eval/variants_mild
name: variants_mild
seed: 6
areas:
  - spec: python/train/configs/areas/val_a.yaml
    trajectories: 10
    variants:
      colour_mild: {trajectories: 10, operations: [{op: colour, gains: [1.07, 1.0, 0.9], saturation: 0.8}]}
      bright_mild: {trajectories: 10, operations: [{op: brightness, gain: 1.15, offset: 10}]}
      contrast_mild: {trajectories: 10, operations: [{op: contrast, factor: 0.75}]}
      haze_mild: {trajectories: 10, operations: [{op: haze, airlight: [215, 220, 228], transmission: [0.75, 0.9], scale_m: 1000, seed: 0}]}
      blur_mild: {trajectories: 10, operations: [{op: blur, sigma_px: 1.2}]}
      jpeg_mild: {trajectories: 10, operations: [{op: jpeg, quality: 25}]}
