kind: terrain
file: terrain.onnx
input: image
output: probabilities
classes:
- other
- building
- road
- vegetation
- water
input_px: 128
output_px: 32
patch_px: 28
output_stride_px: 4
metres_per_pixel: 0.9
footprint_m: 115.2
border: 'dense mode zero-pads the normalised input by 12 px (the mean aerial colour):
  the outer 3 cells of each side see partly padding'
parameters: 899909
trained_steps: 480
model_version: db438d965241252f
sha256: d53b6537fc67481f39901b60a1a71833b144593d7087cf2de00b3bbaf8d642af
parity_max_abs_diff: 6.556510925292969e-07
decoding_sha256: 5bb2f3205acb2f6e41da2cf99702fa7086d8c710874d30b9a00d4811c603ca20
training_config:
  task: terrain
  seed: 0
  data:
    root: null
    cache_dir: null
    tile_gsd_m: 0.9
    crop_px: 60
    batch: 32
    brightness: 0.2
    contrast: 0.2
    channel_gain: 0.08
    noise: 3.0
  model:
    widths:
    - 64
    - 128
    - 256
    dropout: 0.2
    input_px: 128
    mean:
    - 0.238
    - 0.248
    - 0.223
    std:
    - 0.151
    - 0.144
    - 0.146
  train:
    steps: 480
    lr: 0.002
    schedule: cosine
    warmup_steps: 50
    min_lr_ratio: 0.01
    weight_decay: 0.0001
    bf16: false
    channels_last: false
    threads: 1
    log_every: 10
    checkpoint_every: 80
    val_every: 80
    val_per_tile: 20
    val_tiles: 100
    train_tiles: null
