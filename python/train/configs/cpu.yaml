# CPU configuration: the best model this project's 2-core AVX2 development machine trains in
# about two hours. It is the walking-skeleton recipe (skeleton.yaml: two ~1.2 M-parameter
# ResNets, 64 px over 115.2 m, 32 locations × K = 2 views, Adam 1e-3, warm-up + cosine) run
# twice as long: the shipped 4000-step skeleton took 60.5 min of wall time (0.91 s per step
# including validation, 81 pairs/s fp32 in the steps) and was still underfitting (train 73% vs
# val 70% top-1% recall, val recall still rising when the learning rate had decayed), so the
# extra hour goes into steps, not width. 8000 steps ≈ 2 h 1 min on that machine when idle;
# `python -m train.bench_throughput --configs cpu` measures a step on another one.
# Not trained yet (models/README.md).
seed: 0
data:
  footprint_m: 115.2
  input_px: 64
  downsample: 2
  locations: 32
  views: 2
  distinct_tiles: false   # as the shipped skeleton was sampled
model:
  embedding_dim: 16
  radius: 32.0
  # Per-branch channel statistics measured on every 10th train tile (half resolution).
  image:
    block: basic
    stem_width: 32
    stem_kernel: 7
    stem_pool: false
    widths: [32, 64, 128, 256]
    blocks: [1, 1, 1, 1]
    mean: [0.238, 0.248, 0.223]
    std: [0.151, 0.144, 0.146]
  map:
    block: basic
    stem_width: 32
    stem_kernel: 7
    stem_pool: false
    widths: [32, 64, 128, 256]
    blocks: [1, 1, 1, 1]
    mean: [0.871, 0.887, 0.865]
    std: [0.096, 0.062, 0.136]
loss:
  alpha: 0.15
  intra_weight: 0.5
train:
  steps: 8000
  lr: 1.0e-3
  schedule: cosine
  warmup_steps: 200
  min_lr_ratio: 0.01
  bf16: auto
  channels_last: true
  threads: 2
  log_every: 10
  checkpoint_every: 100
  val_every: 250
  val_pairs: 500
