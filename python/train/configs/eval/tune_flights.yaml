# Ordinary flights over the train-tile tuning area (areas/tune/train_a.yaml), for choosing node defaults
# on train tiles before they are checked on the val areas (paper.yaml): paper.yaml's flights (the
# same lengths, camera and node), 60 trajectories over one area.
#   python -m train.evaluate flights --config python/train/configs/eval/tune_flights.yaml --out out/eval/tune_flights [--node-args "..."]
# Twin: tune_kidnapped.yaml (recovery after a jump). docs/reliability.md §1.9 chose the recovery
# tolerance and gate on these two.
name: tune_flights
split: train
seed: 24
models: models
node: build/aerloc_node
node_args: []
workers: 2
cache: out/eval/cache
camera: {footprint_m: 115.2, image_px: 128}
length_km: [1.0, 7.0]
max_steps: 3000
embedding_every: 0
examples: 5
areas:
  - spec: python/train/configs/areas/tune/train_a.yaml
    trajectories: 60
    variants:
      # The same flights with the autopilot's heading at every frame (heading_sigma_deg, docs/heading.md):
      # what chose --heading-flat-sigmas.
      compass: {trajectories: 60, heading_sigma_deg: 10}
