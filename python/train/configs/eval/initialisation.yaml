# Global initialisation, uniform against retrieval-seeded (issue 18 item 2), on the paper
# experiment's three base areas (docs/results/initialisation):
#   python -m train.evaluate flights --config python/train/configs/eval/initialisation.yaml --out out/eval/init_uniform --limit 10
#   python -m train.evaluate flights --config python/train/configs/eval/initialisation.yaml --out out/eval/init_retrieval --limit 10 --node-args "--init retrieval"
# The same trajectories as paper.yaml's base flights (same seed and areas).
name: initialisation
seed: 6
models: models
node: build/aerloc_node
node_args: []
workers: 2
cache: out/eval/cache
camera: {footprint_m: 115.2, image_px: 128}
length_km: [1.0, 7.0]
max_steps: 3000
embedding_every: 0
examples: 5
areas:
  - spec: python/train/configs/areas/val_a.yaml
    trajectories: 100
  - spec: python/train/configs/areas/val_b.yaml
    trajectories: 100
  - spec: python/train/configs/areas/val_c.yaml
    trajectories: 100
