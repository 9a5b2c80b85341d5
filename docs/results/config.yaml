name: paper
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
- 1.0
- 7.0
max_steps: 3000
embedding_every: 10
examples: 5
teleport: null
split: val
areas:
- spec: python/train/configs/areas/val_a.yaml
  trajectories: 100
  variants:
    colour: 20
    bright: 20
    contrast: 20
    haze: 20
    blur: 20
    jpeg: 20
  name: val_a
- spec: python/train/configs/areas/val_b.yaml
  trajectories: 100
  variants: {}
  name: val_b
- spec: python/train/configs/areas/val_c.yaml
  trajectories: 100
  variants: {}
  name: val_c
