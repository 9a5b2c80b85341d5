# Tiny terrain classifier for the tests (tests/python/train/terrain/): a few steps of a
# narrow net on small crops; the tests point data.root and data.cache_dir at synthetic tiles.
task: terrain
seed: 0
data:
  crop_px: 36
  batch: 4
model:
  widths: [8, 8, 16]
  input_px: 32
train:
  steps: 4
  warmup_steps: 2
  log_every: 1
  checkpoint_every: 2
  val_every: 2
  val_per_tile: 8
  val_tiles: null
