# Walking-skeleton model: toolchain.md's measured baseline. Two separate small ResNets
# (~1.2 M parameters each), 64 px inputs covering 115.2 m (128 px at 0.9 m/px), 32 locations
# × K = 2 views, α = 0.15, intra-domain weight 0.5, Adam 1e-3 with warm-up and cosine decay.
# 4000 steps: about one hour on 2 AVX2 cores (0.79 s/step measured); the shipped models/.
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
  steps: 4000
  lr: 1.0e-3
  schedule: cosine
  warmup_steps: 200
  min_lr_ratio: 0.01
  bf16: auto
  channels_last: true
  log_every: 10
  checkpoint_every: 100
  val_every: 250
  val_pairs: 500
