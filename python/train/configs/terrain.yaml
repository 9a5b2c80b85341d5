# Terrain classifier (issue 7, docs/terrain.md): the paper's SAT6-style CNN on 28×28 aerial
# patches at the tiles' native 0.9 m/px, labels decoded from the map half (train.map_classes),
# made fully convolutional (exported: 128 px camera crop → 32×32 class probabilities, stride 4).
# 32 crops of 60 px per step = 2592 labelled patches; one torch thread (the development
# machine has 2 cores shared by several jobs). A first run at widths [32, 64, 128] (226 k
# parameters, 600 steps, 8.5 min) plateaued at train ≈ val ≈ 66% patch accuracy from step 200
# on, i.e. it underfitted: this config doubles the widths (0.90 M parameters, ~2.1 s per step
# measured here under load), 480 steps ≈ 17 min of wall time.
task: terrain
seed: 0
data:
  crop_px: 60
  batch: 32
  brightness: 0.2
  contrast: 0.2
  channel_gain: 0.08
  noise: 3.0
model:
  widths: [64, 128, 256]
  dropout: 0.2
  input_px: 128
  mean: [0.238, 0.248, 0.223]
  std: [0.151, 0.144, 0.146]
train:
  steps: 480
  lr: 2.0e-3
  schedule: cosine
  warmup_steps: 50
  min_lr_ratio: 0.01
  weight_decay: 1.0e-4
  threads: 1
  log_every: 10
  checkpoint_every: 80
  val_every: 80
  val_per_tile: 20
  val_tiles: 100
