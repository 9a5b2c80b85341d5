input_px: 96
footprint_m: 115.2
gsd_m: 1.2
radius: 32.0
embedding_dim: 16
trained_steps: 1000
model_version: d9ac32356d72cc17
onnx:
  image:
    file: image.onnx
    input: image
    output: descriptor
    sha256: b264147b43d0e91a4b9f628a14065df57c6d160d50588d40bb67525a90548c5f
    parity_max_abs_diff: 8.58306884765625e-06
  map:
    file: map.onnx
    input: map
    output: descriptor
    sha256: f20d8bb2720cf9a3fbaf94de1ef7768319e7e89e6c756d06f3ea835461174a3c
    parity_max_abs_diff: 4.76837158203125e-06
    quantised:
      format: QDQ
      weights: int8, per output channel
      activations: uint8, min-max calibrated
      from: map_fp32.onnx
      from_sha256: 1ec677b0004be63e8aff5eaa5a64137518669a49ee3a8a42116a5f658a804ad6
      calibration: map crops of 256 train places (seed 1)
      val_crops: 32
      dz_median: 0.20116329193115234
      dz_p90: 0.4293704032897949
      dz_max: 0.7130184173583984
training_config:
  seed: 0
  data:
    root: null
    cache_dir: null
    tile_gsd_m: 0.9
    downsample: 1
    footprint_m: 115.2
    input_px: 96
    locations: 32
    views: 2
    shift_m: 10.0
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
    distinct_tiles: true
    rotation_negatives: 1
    rotation_always:
    - 1
    shift_negatives: 2
    shift_negative_m:
    - 45.0
    - 100.0
    camera_residual:
      enabled: true
      p: 0.5
      tilt_deg: 5.0
      fov_deg:
      - 20.0
      - 60.0
      edge_distortion: 0.03
    photometric:
      enabled: true
      p_colour: 0.6
      gain_log_range: 0.3
      saturation:
      - 0.3
      - 1.5
      p_exposure: 0.5
      exposure_gain:
      - 0.55
      - 1.6
      exposure_offset:
      - -30.0
      - 35.0
      gamma:
      - 0.7
      - 1.4
      p_contrast: 0.4
      contrast:
      - 0.35
      - 1.3
      p_shadow: 0.2
      shadow_gain:
      - 0.4
      - 0.8
      p_haze: 0.3
      haze_transmission:
      - 0.4
      - 0.95
      airlight:
      - 170.0
      - 250.0
      p_blur: 0.3
      blur_sigma_px:
      - 0.3
      - 2.0
      p_noise: 0.3
      noise_sigma:
      - 1.0
      - 8.0
      p_grey: 0.05
      p_jpeg: 0.3
      jpeg_quality:
      - 5
      - 70
  model:
    embedding_dim: 16
    radius: 32.0
    image:
      backbone: resnet
      pretrained: false
      stages: 7
      head: true
      pooling: flatten
      quarter_turns: null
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
      backbone: resnet
      pretrained: false
      stages: 7
      head: true
      pooling: flatten
      quarter_turns:
        invariant: 4
        sign: 2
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
    intra_weight: 1.0
    reduction: triplet_mean
    turn_weight: 0.5
  projection_tuning:
    bank_batches: 300
    trainable_blocks: 0
  train:
    steps: 1000
    lr: 0.0003
    schedule: cosine
    warmup_steps: 50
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
    init_from: out/v9_models
