# Building detector (issue 7, second paper's object detection; docs/detection.md): CenterNet
# on 128 px aerial crops at 0.9 m/px (the embedding's 115.2 m camera square at full
# resolution), 0.32 M parameters, labels from the map half of the train tiles. 1000 steps ×
# 16 crops: 15 min on one core of the contended 2-core development machine (1 torch thread,
# nice 10); the shipped models/detector.onnx (card: models/README.md, "Building detector").
task: detector
seed: 0
data:
  downsample: 1
  footprint_m: 115.2
  input_px: 128
  batch: 16
model:
  widths: [16, 32, 64, 128]
  blocks: [1, 1, 1]
  head_width: 32
detector:
  min_area_m2: 16.0      # the objects of train.terrain_map (its defaults)
  max_area_m2: 2000.0
  tune_tiles: 50
train:
  steps: 1000
  lr: 2.0e-3
  warmup_steps: 50
  threads: 1
  checkpoint_every: 100
  val_every: 500
  val_crops: 200
