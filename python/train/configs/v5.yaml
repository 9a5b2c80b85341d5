# Embedding v5 (issue 13): v3's recipe from scratch, with the half turn always a negative, for a
# run of hours rather than v3's 85 min.
# v4 (v3 trained on for 65 min with the half turn always a negative) left the half-turned map at
# v3's distance from its image; models/README names a longer run from scratch with those
# negatives as the next step. From v4.yaml (rotation negatives 3 with rotation_always [4],
# photometric augmentation of the aerial branch, eq. 1 as written, distinct tiles, flatten
# pooling on both branches), changed:
#   - no warm start: flatten pooling and the half-turn negatives from step 0;
#   - 6000 steps at v3's learning rate (1e-3, cosine, 200 warm-up steps): ~5 h at ~3 s per step
#     (fp32, 2 threads on the 2-core EPYC), so the run spans sessions: rerunning the command
#     resumes from runs/v5's last checkpoint (train.training.trainer), `--until-step S` stops at S.
#   python -m train.train --config train/configs/v5.yaml --out ../runs/v5 [--until-step S]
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
  steps: 6000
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
