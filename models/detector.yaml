kind: detector
file: detector.onnx
input: image
outputs:
- heatmap
- box
object_classes:
- building
input_px: 128
footprint_m: 115.2
metres_per_pixel: 0.9
output_stride_px: 4
detection_threshold: 0.3
threshold_choice:
  'on': last 50 train tiles (never trained on)
  threshold: 0.3
  precision: 0.19555555555555557
  recall: 0.21663442940038685
  f1: 0.2055560190206057
  true_positives: 1232
  false_positives: 5068
  false_negatives: 4455
  count_mae: 3.082
  count_bias: 0.792
  count_correlation: 0.7937078362280878
parameters: 319541
trained_steps: 1000
model_version: e698b363e3fae483
sha256: 5d349ca403f44946687d0c1b7170f91f612fd38c68af1293e91dd725fbfb7140
parity_max_abs_diff:
  heatmap: 5.960464477539062e-07
  box: 6.4849853515625e-05
decoding_sha256: 5bb2f3205acb2f6e41da2cf99702fa7086d8c710874d30b9a00d4811c603ca20
training_config:
  task: detector
  seed: 0
  data:
    root: null
    cache_dir: null
    tile_gsd_m: 0.9
    downsample: 1
    footprint_m: 115.2
    input_px: 128
    batch: 16
  model:
    widths:
    - 16
    - 32
    - 64
    - 128
    blocks:
    - 1
    - 1
    - 1
    head_width: 32
    mean:
    - 0.238
    - 0.248
    - 0.223
    std:
    - 0.151
    - 0.144
    - 0.146
  detector:
    min_area_m2: 16.0
    max_area_m2: 2000.0
    tune_tiles: 50
    scale_range:
    - 0.9
    - 1.1
    colour_jitter: 0.2
    sigma_factor: 0.15
    min_sigma: 0.5
  loss:
    box_weight: 1.0
  train:
    steps: 1000
    lr: 0.002
    schedule: cosine
    warmup_steps: 50
    min_lr_ratio: 0.01
    weight_decay: 0.0001
    bf16: false
    channels_last: false
    threads: 1
    log_every: 10
    checkpoint_every: 100
    val_every: 500
    val_crops: 200
    val_tiles: null
    train_tiles: null
