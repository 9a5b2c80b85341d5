# Paper §IV: ResNet50 image branch, ResNet18 map branch, 128 px inputs, n = 25 locations ×
# K = 10 views, Adam 4e-5 constant for 1e6 iterations. The paper starts from Places365 /
# ImageNet weights; none are available here, so this trains from scratch (ImageNet channel
# statistics kept for a later switch to pretrained weights). 128 px over the same 115.2 m
# footprint as the skeleton means full-resolution tiles (downsample 1, 0.9 m/px).
# α: the paper does not print its value; 0.15 as the skeleton (--set loss.alpha=…).
# Multi-GPU: `torchrun --nproc_per_node=N -m train.train --config train/configs/paper.yaml
# --out …` samples 25 × 10 pairs on *each* rank: one Adam step then averages the gradients of
# N × 250 pairs (triplets stay within a rank's batch; lr is not rescaled). For the paper's
# 250-pair step on N GPUs, pass --set data.locations=… so that N × locations ≈ 25.
# On the 2-core dev CPU a step takes ~45 s idle (148 s measured under load; models/README.md):
# a GPU configuration.
seed: 0
data:
  footprint_m: 115.2
  input_px: 128
  downsample: 1
  locations: 25
  views: 10
model:
  embedding_dim: 16
  radius: 32.0
  image:
    block: bottleneck
    stem_width: 64
    stem_kernel: 7
    stem_pool: true
    widths: [64, 128, 256, 512]
    blocks: [3, 4, 6, 3]
  map:
    block: basic
    stem_width: 64
    stem_kernel: 7
    stem_pool: true
    widths: [64, 128, 256, 512]
    blocks: [2, 2, 2, 2]
loss:
  alpha: 0.15
  intra_weight: 0.5
train:
  steps: 1000000
  lr: 4.0e-5
  schedule: constant
  bf16: auto
  channels_last: true
  log_every: 50
  checkpoint_every: 1000
  val_every: 5000
  val_pairs: 500
