name: large_area
seed: 18
models: models
node: build/aerloc_node
node_args:
- --init
- uniform
- --recovery-injection
- uniform
workers: 2
cache: out/eval/cache
data_root: null
grid_args: {}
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
split: val
areas:
- spec: python/train/configs/areas/large/val_large.yaml
  trajectories: 20
  variants: {}
  name: val_large
