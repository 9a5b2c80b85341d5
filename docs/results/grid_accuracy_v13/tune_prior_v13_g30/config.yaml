name: tune_prior_g30
seed: 18
models: models
node: build/aerloc_node
node_args: []
workers: 2
cache: out/eval/cache
data_root: null
grid_args:
  spacing: 30
terrain_map: false
camera:
  footprint_m: 115.2
  image_px: 128
length_km:
- 3.0
- 4.0
max_steps: 3000
embedding_every: 0
examples: 5
teleport: null
split: train
areas:
- spec: python/train/configs/areas/tune/train_a.yaml
  trajectories: 20
  variants:
    prior_1km:
      trajectories: 20
      prior_radius_m: 1000
  name: train_a
