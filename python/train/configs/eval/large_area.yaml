# A 151.6 km² area (issue 18 item 5), 5.8 × the paper experiment's: global initialisation, uniform
# against retrieval-seeded, on the same flights (docs/results/large_area):
#   python -m train.evaluate flights --config python/train/configs/eval/large_area.yaml --out out/eval/large_retrieval
#   python -m train.evaluate flights --config python/train/configs/eval/large_area.yaml --out out/eval/large_uniform --node-args "--init uniform --recovery-injection uniform"
# 3–4 km flights: about 600–800 steps, so that "locked within 300 steps" (the issue's target) and
# the later locks are both seen. The grid (80 m, 16 orientations, int8: 176 × 136 nodes) is built
# once into the cache.
name: large_area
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
areas:
  - spec: python/train/configs/areas/large/val_large.yaml
    trajectories: 20
