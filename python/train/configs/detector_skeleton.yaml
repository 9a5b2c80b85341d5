# Tiny detector for tests: a few steps on small crops, every code path of the real config.
task: detector
seed: 0
data:
  downsample: 1
  footprint_m: 32.0
  input_px: 32
  batch: 4
model:
  widths: [4, 8, 8]
  blocks: [1, 1]
  head_width: 8
detector:
  tune_tiles: 1
train:
  steps: 4
  warmup_steps: 2
  threads: 1
  log_every: 1
  checkpoint_every: 2
  val_every: 2
  val_crops: 8
