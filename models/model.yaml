input_px: 64
footprint_m: 115.2
gsd_m: 1.8
radius: 32.0
embedding_dim: 16
trained_steps: 4000
model_version: f35ae306e123fd99
onnx:
  image:
    file: image.onnx
    input: image
    output: descriptor
    sha256: eb57de64953814b017329e164d3ae1efb67f31c8a731e6e54fd866e4eef069f2
    parity_max_abs_diff: 1.049041748046875e-05
  map:
    file: map.onnx
    input: map
    output: descriptor
    sha256: 7bb9560f3ee1991a3046815007b534650c6154cb5398ebb58ff73bd7c3587d4e
    parity_max_abs_diff: 1.1444091796875e-05
training_config:
  seed: 0
  data:
    root: null
    cache_dir: null
    tile_gsd_m: 0.9
    downsample: 2
    footprint_m: 115.2
    input_px: 64
    locations: 32
    views: 2
    shift_m: 30.0
    scale_range:
    - 0.707
    - 1.414
    yaw_jitter_deg: 5.0
    erasing:
      p: 0.5
      area:
      - 0.02
      - 0.33
      aspect:
      - 0.3
      - 3.3
  model:
    embedding_dim: 16
    radius: 32.0
    image:
      block: basic
      stem_width: 32
      stem_kernel: 7
      stem_pool: false
      widths:
      - 32
      - 64
      - 128
      - 256
      blocks:
      - 1
      - 1
      - 1
      - 1
      mean:
      - 0.238
      - 0.248
      - 0.223
      std:
      - 0.151
      - 0.144
      - 0.146
    map:
      block: basic
      stem_width: 32
      stem_kernel: 7
      stem_pool: false
      widths:
      - 32
      - 64
      - 128
      - 256
      blocks:
      - 1
      - 1
      - 1
      - 1
      mean:
      - 0.871
      - 0.887
      - 0.865
      std:
      - 0.096
      - 0.062
      - 0.136
  loss:
    alpha: 0.15
    intra_weight: 0.5
  train:
    steps: 4000
    lr: 0.001
    schedule: cosine
    warmup_steps: 200
    min_lr_ratio: 0.01
    weight_decay: 0.0
    bf16: auto
    channels_last: true
    threads: 2
    log_every: 10
    checkpoint_every: 100
    val_every: 250
    val_pairs: 500
    val_tiles: null
    train_tiles: null
