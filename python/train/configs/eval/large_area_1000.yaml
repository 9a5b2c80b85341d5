# The flights of large_area.yaml (the 151.6 km² val_large area, the same seeds and lengths), with the
# node's grid built over a 1,000 km² map around it (issue 18 item 5): val_large's tiles where they
# are and 2910 map-only distractor tiles, val tiles unused by val_large or mirrored
# (python/train/configs/areas/large/val_1000.yaml, train.sim.distractors). The aircraft flies only
# over val_large's real tiles. Global initialisation, uniform against retrieval-seeded:
#   python -m train.evaluate flights --config python/train/configs/eval/large_area_1000.yaml --out out/eval/large1000_retrieval
#   python -m train.evaluate flights --config python/train/configs/eval/large_area_1000.yaml --out out/eval/large1000_uniform --node-args "--init uniform --recovery-injection uniform"
# The grid (80 m, 16 orientations, int8: 473 × 331 nodes, 40 MB) is built once into the cache.
name: large_area_1000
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
    grid_spec: python/train/configs/areas/large/val_1000.yaml
    trajectories: 20
