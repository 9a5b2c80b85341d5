# Starting from a prior on train tiles (issue 18): large_area_prior.yaml's 1 km prior flown over
# the train-tile tuning area (areas/tune/train_a.yaml, 26.2 km²), so that what speeds up a lock
# from a prior is chosen on train tiles before it is checked on val_large. The base row is the
# global, retrieval-seeded start of the same flights.
#   python -m train.evaluate flights --config python/train/configs/eval/tune_prior.yaml --out out/eval/tune_prior [--node-args "..."]
# Lock curves: python -m train.evaluate lock-curves (docs/results/large_area).
name: tune_prior
split: train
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
  - spec: python/train/configs/areas/tune/train_a.yaml
    trajectories: 20
    variants:
      prior_1km: {trajectories: 20, prior_radius_m: 1000}
