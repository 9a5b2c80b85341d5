name: kidnapped
seed: 6
models: models
node: build/aerloc_node
node_args: []
workers: 2
cache: out/eval/cache
data_root: null
grid_args: {}
terrain_map: false
camera:
  footprint_m: 115.2
  image_px: 128
length_km:
- 4.0
- 6.0
max_steps: 3000
embedding_every: 0
examples: 5
teleport:
  at_fraction: 0.5
  distance_m:
  - 2000.0
  - 3000.0
split: val
areas:
- spec: python/train/configs/areas/val_a.yaml
  trajectories: 20
  variants: {}
  name: val_a
- spec: python/train/configs/areas/val_b.yaml
  trajectories: 20
  variants: {}
  name: val_b
