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
  trajectories: 20
  variants:
    prior_250m:
      trajectories: 20
      prior_radius_m: 250
    prior_1km:
      trajectories: 20
      prior_radius_m: 1000
    prior_1km_heading:
      trajectories: 20
      prior_radius_m: 1000
      prior_yaw_sigma_deg: 10
    prior_5km:
      trajectories: 20
      prior_radius_m: 5000
  name: val_large
