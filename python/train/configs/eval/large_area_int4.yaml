# The 4-bit grid (issue 18, node memory): large_area_prior.yaml's global and 1 km prior flights
# over val_large (the same seeds and lengths) with the grid stored as int4 (half of int8's bytes,
# docs/grid_format.md) instead of int8. Run it beside the int8 baseline:
#   python -m train.evaluate flights --config python/train/configs/eval/large_area_prior.yaml --variants none,prior_1km --out out/eval/large_int8
#   python -m train.evaluate flights --config python/train/configs/eval/large_area_int4.yaml --out out/eval/large_int4
# (docs/results/large_area, "A 4-bit grid").
name: large_area_int4
seed: 18
models: models
node: build/aerloc_node
node_args: []
workers: 2
cache: out/eval/cache
camera: {footprint_m: 115.2, image_px: 128}
length_km: [3.0, 4.0]
max_steps: 3000
embedding_every: 0
examples: 5
grid_args: {dtype: int4}
areas:
  - spec: python/train/configs/areas/large/val_large.yaml
    trajectories: 20
    variants:
      prior_1km: {trajectories: 20, prior_radius_m: 1000}
