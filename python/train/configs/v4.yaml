# Embedding v4 (issue 13): the shipped v3 trained on, with the half turn always among the
# rotation negatives.
# From v3.yaml (rotation negatives, photometric augmentation of the aerial branch, eq. 1 as
# written, distinct tiles, flatten pooling), changed:
#   - rotation_negatives 3 with rotation_always [4]: every location's map turned by 180° is a
#     negative, beside two other offsets drawn from the remaining six. v3 (two offsets drawn
#     uniformly) still retrieved the half-turned map for 36.6% of val images, against ≤ 14.4%
#     for every other offset;
#   - warm start from the shipped export (train.init_from: models, train.embedding.from_export:
#     v3's run directory does not ship), learning rate 1.5e-4 (v3: 1e-3; 5e-4 dropped the
#     500-pair val top-1% from v3's 79.8% to 63.8% by step 250), 1300 steps: what the session's
#     time allowed at ~3.3 s per step (fp32 on the 2-core EPYC, 2 threads);
#   - 2 threads.
seed: 0
data:
  footprint_m: 115.2
  input_px: 64
  downsample: 2
  locations: 32
  views: 2
  distinct_tiles: true
  rotation_negatives: 3
  rotation_always: [4]
  photometric:
    enabled: true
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
    pooling: flatten
    mean: [0.238, 0.248, 0.223]
    std: [0.151, 0.144, 0.146]
  map:
    block: basic
    stem_width: 32
    stem_kernel: 7
    stem_pool: false
    widths: [32, 64, 128, 256]
    blocks: [1, 1, 1, 1]
    pooling: flatten
    mean: [0.871, 0.887, 0.865]
    std: [0.096, 0.062, 0.136]
loss:
  alpha: 0.15
  intra_weight: 1.0
  reduction: triplet_mean
train:
  steps: 1300
  lr: 1.5e-4
  schedule: cosine
  warmup_steps: 50
  min_lr_ratio: 0.01
  bf16: auto
  channels_last: true
  threads: 2
  log_every: 10
  checkpoint_every: 100
  val_every: 250
  val_pairs: 500
  init_from: models
