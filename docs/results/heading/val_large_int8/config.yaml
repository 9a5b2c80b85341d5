name: large_area_prior
seed: 18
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
- 3.0
- 4.0
max_steps: 3000
embedding_every: 0
examples: 5
teleport: null
split: val
areas:
- spec: python/train/configs/areas/large/val_large.yaml
  trajectories: 0
  variants:
    prior_1km_compass:
      trajectories: 20
      prior_radius_m: 1000
      heading_sigma_deg: 10
    compass:
      trajectories: 20
      heading_sigma_deg: 10
  name: val_large
