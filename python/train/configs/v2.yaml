# Embedding v2 (issue 13): the skeleton's networks and 64 px input (node cost), trained to tell
# orientations apart and to ignore the camera's appearance:
#   - rotation negatives: 2 map crops per location at the same place turned by other multiples
#     of 45° (data.rotation_negatives), negatives of its image and of its map in eq. 1;
#   - photometric and degradation augmentation of the aerial branch (train.embedding.photometric, ranges
#     wider than the evaluation's appearance variants);
#   - eq. 1 as written: every triplet weighs the same (loss.reduction triplet_mean, intra 1);
#   - locations on distinct tiles (no two "different" locations share ground).
seed: 0
data:
  footprint_m: 115.2
  input_px: 64
  downsample: 2
  locations: 32
  views: 2
  distinct_tiles: true
  rotation_negatives: 2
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
  intra_weight: 1.0
  reduction: triplet_mean
train:
  steps: 4500
  lr: 1.0e-3
  schedule: cosine
  warmup_steps: 200
  min_lr_ratio: 0.01
  bf16: auto
  channels_last: true
  threads: 1
  log_every: 10
  checkpoint_every: 100
  val_every: 250
  val_pairs: 500
