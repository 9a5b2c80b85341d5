name: tune_flights
seed: 24
models: out/quant_bench/models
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
embedding_every: 0
examples: 5
teleport: null
split: train
areas:
- spec: python/train/configs/areas/tune/train_a.yaml
  trajectories: 60
  variants: {}
  name: train_a
