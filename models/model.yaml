input_px: 64
footprint_m: 115.2
gsd_m: 1.8
radius: 32.0
embedding_dim: 16
trained_steps: 4000
onnx:
  image:
    file: image.onnx
    input: image
    output: descriptor
    sha256: 62c76a324c85b5c4f4116299539792c9076a24c6d5aaf6b860fb72118640c518
    parity_max_abs_diff: 1.049041748046875e-05
  map:
    file: map.onnx
    input: map
    output: descriptor
    sha256: 1f8e8df8c0dc5392154ba98badd39b7c424bebfa244c4599b8224b8e4a77310c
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
