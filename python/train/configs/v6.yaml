# Embedding v6 (issue 13, shipped): v3 at 96 px from the full-resolution tiles, warm-started
# from the v3 export, with the camera-residual augmentation (issue 19 item 5).
# base: v3.yaml (rotation negatives, photometric augmentation of the aerial branch, eq. 1 as
# written, distinct tiles, flatten pooling), changed:
#   - input 96 px over the same 115.2 m (1.2 m/px) from tiles decoded at full resolution
#     (downsample 1, 0.9 m/px): v3's 64 px from the half-resolution store (1.8 m/px) lose single
#     buildings, which is what tells a block from itself turned by 180° (the street grid does
#     not). The image branch costs ~2.25× v3's per frame, inside the 8 ms budget;
#   - warm start from the v3 export: every convolution; the projections start afresh, since the
#     flattened 6 × 6 × 256 map no longer fits v3's 4 × 4. The run read v3 from models/, where
#     v6 now is; v3's files are those of commit 6aeea50:
#       mkdir -p out/v3_models && for f in image.onnx map.onnx model.yaml; do
#         git show 6aeea50:models/$f > out/v3_models/$f; done
#   - camera_residual: the residual tilt and lens distortion that rectification leaves (±5°,
#     ±3% at the edge), on half the aerial views;
#   - learning rate 5e-4 with 100 warm-up steps: the projections are new, the convolutions see
#     a finer ground resolution than they were trained at;
#   - 2 threads.
base: v3.yaml
data:
  input_px: 96
  downsample: 1
  camera_residual:
    enabled: true
train:
  steps: 2000
  lr: 5.0e-4
  threads: 2
  init_from: out/v3_models
