# Embedding v6 (issue 13, shipped): v3 at 96 px from the full-resolution tiles, warm-started
# from the v3 export, with the camera-residual augmentation (issue 19 item 5).
# From v3.yaml (rotation negatives, photometric augmentation of the aerial branch, eq. 1 as
# written, distinct tiles, flatten pooling), changed:
#   - input 96 px over the same 115.2 m (1.2 m/px) from tiles decoded at full resolution
#     (downsample 1, 0.9 m/px): v3's 64 px from the half-resolution store (1.8 m/px) lose single
#     buildings, which is what tells a block from itself turned by 180° (the street grid does
#     not). The image branch costs ~2.25× v3's per frame, inside the 8 ms budget;
#   - warm start from the v3 export: every convolution; the projections start afresh, since the
#     flattened 6 × 6 × 256 map no longer fits v3's 4 × 4. The run read v3 from models/, where
#     v6 now is; v3's files are those of commit 6aeea50:
#       mkdir -p out/v3_models && for f in image.onnx map.onnx model.yaml; do
#         git show 6aeea50:models/$f > out/v3_models/$f; done
#   - camera_residual: the residual tilt and lens distortion that rectification leaves (±5°,
#     ±3% at the edge), on half the aerial views;
#   - learning rate 5e-4 with 100 warm-up steps: the projections are new, the convolutions see
#     a finer ground resolution than they were trained at;
#   - 2 threads.
seed: 0
data:
  footprint_m: 115.2
  input_px: 96
  downsample: 1
  locations: 32
  views: 2
  distinct_tiles: true
  rotation_negatives: 2
  camera_residual:
    enabled: true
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
  steps: 2000
  lr: 5.0e-4
  schedule: cosine
  warmup_steps: 100
  min_lr_ratio: 0.01
  bf16: auto
  channels_last: true
  threads: 2
  log_every: 10
  checkpoint_every: 100
  val_every: 250
  val_pairs: 500
  init_from: out/v3_models
