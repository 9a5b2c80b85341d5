# Kidnapped flights over the train-tile tuning area (areas/tune/train_a.yaml): kidnapped.yaml's jump of
# 2–3 km half way through 4–6 km flights, 40 trajectories, for choosing recovery defaults on train
# tiles before they are checked on the val areas (kidnapped.yaml).
#   python -m train.evaluate flights --config python/train/configs/eval/tune_kidnapped.yaml --out out/eval/tune_kidnapped [--node-args "..."]
name: tune_kidnapped
split: train
seed: 24
length_km: [4.0, 6.0]
teleport: {at_fraction: 0.5, distance_m: [2000, 3000]}
embedding_every: 0
areas:
  - spec: python/train/configs/areas/tune/train_a.yaml
    trajectories: 40
    variants:
      # The same flights with the autopilot's heading at every frame (docs/heading.md): recovery
      # with a compass.
      compass: {trajectories: 40, heading_sigma_deg: 10}
