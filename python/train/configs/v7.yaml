# Embedding v7 (issues 13 and 14): the shipped v6 trained on with the negatives a tracking
# filter needs: the same block 45–100 m away, and the same place turned by 180°.
# base: v6.yaml (96 px from the full-resolution tiles, rotation negatives, photometric and
# camera-residual augmentation of the aerial branch, eq. 1 as written, distinct tiles, flatten
# pooling), changed:
#   - shift_m 10 (v6: 30), so two views of a location lie at most 28 m apart, and two shift
#     negatives per location, its first view moved by U(45, 100) m on its own tile: v6 matched
#     views shifted by up to ±30 m as positives, and a found track slid 40–70 m off the truth
#     while the camera still matched (docs/results/tracking_2026-12-24);
#   - rotation_negatives 3 with rotation_always [4]: the half turn among every location's
#     negatives (v6 retrieved the half-turned map for 43.9% of images; v4 tried this at 64 px);
#   - warm start from every tensor of the v6 export (same input size, so the projections too),
#     learning rate 3e-4 with 50 warm-up steps, 6000 steps (0.55 s per step on the idle 2-core EPYC). The run read v6 from out/v6_models, the files of
#     commit 642f1d2:
#       mkdir -p out/v6_models && for f in image.onnx map.onnx model.yaml; do
#         git show 642f1d2:models/$f > out/v6_models/$f; done
base: v6.yaml
data:
  shift_m: 10.0
  shift_negatives: 2
  shift_negative_m: [45.0, 100.0]
  rotation_negatives: 3
  rotation_always: [4]
train:
  steps: 6000
  lr: 3.0e-4
  warmup_steps: 50
  threads: 2
  init_from: out/v6_models
